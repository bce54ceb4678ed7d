"""The layouts of config/foxglove/ in the Foxglove app's current layout format.

``run.json``, ``compare_laws.json`` and ``bluerov2.json`` are in the format Lichtblick (and
Foxglove Studio before it) reads and writes: ``configById`` and a mosaic ``layout`` tree. The
Foxglove app's own format (``version`` 1, nested ``split``/``tabs`` containers) is built here
with the ``foxglove.layouts`` model of the pinned ``foxglove-sdk``, from the same panel
configurations, into ``NAME.foxglove.json``; test_layouts.py checks that the committed files
are what this builds. Rebuild them with::

    .venv/bin/python test/foxglove/foxglove_format.py
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import foxglove.layouts as fl

LAYOUTS = Path(__file__).resolve().parents[2] / 'config' / 'foxglove'
NAMES = ('run', 'compare_laws', 'bluerov2')
TITLE_KEYS = ('foxglovePanelTitle', 'lichtblickPanelTitle')


def content(node: Any, config_by_id: dict[str, Any]) -> Any:
    """A mosaic node (a panel id or a split) as a foxglove.layouts container or panel."""
    if isinstance(node, dict):
        share = float(node.get('splitPercentage', 50))
        return fl.SplitContainer(direction=node['direction'], items=[
            fl.SplitItem(proportion=share, content=content(node['first'], config_by_id)),
            fl.SplitItem(proportion=100 - share,
                         content=content(node['second'], config_by_id))])
    kind = node.split('!')[0]
    config = dict(config_by_id[node])
    if kind == 'Tab':
        return fl.TabContainer(selected_tab_index=config['activeTabIdx'], tabs=[
            fl.TabItem(title=tab['title'], content=content(tab['layout'], config_by_id))
            for tab in config['tabs']])
    title = None
    for key in TITLE_KEYS:
        title = config.pop(key, title)
    return fl.Panel(panel_type=kind, config=config, title=title, version=1)


def foxglove_layout(name: str) -> dict[str, Any]:
    legacy = json.loads((LAYOUTS / f'{name}.json').read_text(encoding='utf-8'))
    layout = fl.Layout(content=content(legacy['layout'], legacy['configById']),
                       variables=legacy.get('globalVariables') or None)
    return json.loads(layout.to_json())


def text(name: str) -> str:
    return json.dumps(foxglove_layout(name), indent=2, ensure_ascii=False) + '\n'


if __name__ == '__main__':
    for name in NAMES:
        (LAYOUTS / f'{name}.foxglove.json').write_text(text(name), encoding='utf-8')
        print(f'wrote {LAYOUTS / f"{name}.foxglove.json"}')
