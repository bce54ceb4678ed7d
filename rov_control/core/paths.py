"""Where the package's shared files (config/, launch/) are: installed share dir or source tree."""

from __future__ import annotations

from pathlib import Path

PACKAGE = 'rov_control'


def share_dir() -> Path:
    """``share/rov_control`` of an installed package, else the source checkout's root."""
    source_root = Path(__file__).resolve().parents[2]
    if (source_root / 'package.xml').is_file() and (source_root / 'config').is_dir():
        return source_root
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(PACKAGE))
    except Exception:  # noqa: BLE001 - any failure means: not installed through ament
        return source_root


def config_dir() -> Path:
    return share_dir() / 'config'


def config_file(name: str) -> Path:
    return config_dir() / name
