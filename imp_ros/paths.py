"""Where the project's files are: source tree, installed share, robot models.

Imports no rclpy, so it is cheap to use from tests and tools.
"""
from __future__ import annotations

import sysconfig
from pathlib import Path

PACKAGE_NAME = 'imp_ros'
_UR5_RELATIVE = Path('example-robot-data', 'robots', 'ur_description', 'urdf', 'ur5_robot.urdf')


def repo_root() -> Path:
    """The source tree's root (the folder holding package.xml and config/)."""
    return Path(__file__).resolve().parent.parent


def _installed_share() -> Path | None:
    """share/imp_ros found through ament_index_python, or None."""
    try:
        from ament_index_python.packages import get_package_share_directory
    except ImportError:
        return None
    try:
        return Path(get_package_share_directory(PACKAGE_NAME))
    except Exception:  # PackageNotFoundError, or AMENT_PREFIX_PATH unset
        return None


def config_dir(required: str | None = None) -> Path:
    """The config folder: the installed share/imp_ros/config when ament_index finds it
    and it holds `required` (a path relative to config/, or any file when None),
    else the source tree's config/."""
    share = _installed_share()
    if share is not None:
        installed = share / 'config'
        if required is not None:
            if (installed / required).exists():
                return installed
        elif installed.is_dir() and any(installed.iterdir()):
            return installed
    return repo_root() / 'config'


def fastdds_profiles() -> Path:
    """The Fast DDS profile file of every imp_ros process (config/fastdds.xml), for
    ``FASTRTPS_DEFAULT_PROFILES_FILE``."""
    return config_dir('fastdds.xml') / 'fastdds.xml'


def _scenario_dirs() -> list[Path]:
    """Scenario folders to look in, the preferred one first, without repeats."""
    dirs: list[Path] = []
    for d in (config_dir() / 'scenarios', repo_root() / 'config' / 'scenarios'):
        if d not in dirs:
            dirs.append(d)
    return dirs


def shipped_scenarios() -> list[str]:
    """Names (without .yaml) of the scenarios shipped in config/scenarios."""
    names: set[str] = set()
    for d in _scenario_dirs():
        if d.is_dir():
            names.update(p.stem for p in d.glob('*.yaml'))
    return sorted(names)


def scenario_path(name_or_path: str) -> Path:
    """An existing file path as is, else config/scenarios/<name>[.yaml].

    Raises FileNotFoundError listing the shipped scenarios."""
    given = Path(name_or_path).expanduser()
    if given.is_file():
        return given
    name = str(name_or_path)
    candidates = [name] if name.endswith(('.yaml', '.yml')) else [name + '.yaml', name]
    for d in _scenario_dirs():
        for c in candidates:
            p = d / c
            if p.is_file():
                return p
    shipped = ', '.join(shipped_scenarios()) or '(none)'
    raise FileNotFoundError(
        f'scenario {name_or_path!r} not found: not a file, and not in '
        f'{_scenario_dirs()[0]}. Shipped scenarios: {shipped}')


def _site_packages() -> Path:
    return Path(sysconfig.get_paths()['purelib'])


def robot_package_dirs() -> list[str]:
    """Folders that resolve package:// URIs of the robot models (Pinocchio package_dirs)."""
    return [str(_site_packages() / 'cmeel.prefix' / 'share')]


def ur5_urdf_path() -> Path:
    """The UR5 URDF shipped by the example-robot-data wheel (6 joints)."""
    path = _site_packages() / 'cmeel.prefix' / 'share' / _UR5_RELATIVE
    if not path.is_file():
        raise FileNotFoundError(
            f'UR5 URDF not found at {path}: is example-robot-data==6.0.0 installed in this '
            f'interpreter ({sysconfig.get_paths()["purelib"]})? Run tools/bootstrap.sh.')
    return path
