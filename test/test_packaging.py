"""Packaging checks: imp_msgs build, type hashes, imp_ros.paths, package.xml, setup.py, pins."""
from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
MSG_DIR = ROOT / 'msg_defs' / 'msg'
MSG_FILES = sorted(MSG_DIR.glob('*.msg'))
MSG_NAMES = [p.stem for p in MSG_FILES]

# Top-level modules that are ROS packages (need an exec_depend), beyond the suffix rule.
ROS_MODULES = {
    'rclpy', 'std_srvs', 'rosgraph_msgs', 'imp_msgs', 'ament_index_python',
    'rosidl_runtime_py', 'rosidl_parser', 'rpyutils', 'launch', 'launch_ros',
    'tf2_ros', 'message_filters', 'rosbag2_py',
}
ROS_SUFFIXES = ('_msgs', '_srvs', '_interfaces')


def _msg_fields(path: Path) -> list[str]:
    """Field names declared in a .msg file (constants and comments left out)."""
    fields = []
    for line in path.read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) >= 2 and '=' not in line:  # `TYPE NAME=VALUE` / `TYPE NAME = VALUE` are constants
            fields.append(parts[1])
    return fields


def _msg_class(name: str):
    import imp_msgs.msg
    return getattr(imp_msgs.msg, name)


# --- (a) imp_msgs imports, fields match the .msg files ----------------------------

def test_msg_files_present():
    assert {'ObjectStates', 'PlannerStatus'} <= set(MSG_NAMES)


def test_imp_msgs_import_and_named_fields():
    from imp_msgs.msg import ObjectStates, PlannerStatus
    o = ObjectStates()
    for f in ('header', 'names', 'kinds', 'x', 'y', 'z', 'yaw', 'radius', 'contact_force'):
        assert hasattr(o, f), f
    p = PlannerStatus()
    for f in ('header', 'active_target', 'target_count', 'reached_time'):
        assert hasattr(p, f), f


@pytest.mark.parametrize('name', MSG_NAMES)
def test_generated_fields_match_msg_file(name):
    cls = _msg_class(name)
    generated = list(cls.get_fields_and_field_types())
    assert generated == _msg_fields(MSG_DIR / f'{name}.msg'), (
        f'imp_msgs/{name} is stale: rebuild with tools/bootstrap.sh')


# --- (b) type hashes: rosidl build == rosbags == what rmw announces ---------------------

def _rosbags_hash(name: str) -> str:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for p in MSG_FILES:  # register all, in case one message nests another
        types.update(get_types_from_msg(p.read_text(), f'imp_msgs/msg/{p.stem}'))
    store.register(types)
    return store.hash_rihs01(f'imp_msgs/msg/{name}')


def _installed_share(package: str) -> Path:
    from ament_index_python.packages import get_package_share_directory
    try:
        return Path(get_package_share_directory(package))
    except Exception:  # AMENT_PREFIX_PATH unset: the venv prefix is where it lives
        return Path(sys.prefix) / 'share' / package


@pytest.mark.parametrize('name', MSG_NAMES)
def test_type_hash_of_build_matches_rosbags(name):
    """The hash rosidl computed at build time (share/imp_msgs/msg/<Name>.json) equals
    the one rosbags computes from the .msg text: recorded bags describe the same type."""
    desc = json.loads((_installed_share('imp_msgs') / 'msg' / f'{name}.json').read_text())
    built = {h['type_name']: h['hash_string'] for h in desc['type_hashes']}
    assert built[f'imp_msgs/msg/{name}'] == _rosbags_hash(name)


def test_type_hash_announced_by_rmw():
    """The hash the typesupport gives the middleware at run time (seen through the
    graph API on a local publisher) equals the rosbags hash."""
    import rclpy
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node('imp_packaging_type_hash', context=ctx)
        try:
            for name in MSG_NAMES:
                topic = f'/imp_packaging_hash_{name.lower()}'
                node.create_publisher(_msg_class(name), topic, 1)
                infos = []
                deadline = time.monotonic() + 5.0
                while not infos and time.monotonic() < deadline:
                    infos = node.get_publishers_info_by_topic(topic)
                    if not infos:
                        time.sleep(0.01)
                assert infos, f'own publisher on {topic} never showed in the graph'
                if not hasattr(infos[0], 'topic_type_hash'):
                    pytest.skip('this rclpy does not report topic_type_hash')
                assert str(infos[0].topic_type_hash) == _rosbags_hash(name), name
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


# --- (c) imp_ros.paths -------------------------------------------------------------

def test_paths_imports_no_rclpy():
    code = 'import sys, imp_ros.paths; sys.exit(1 if "rclpy" in sys.modules else 0)'
    assert subprocess.run([sys.executable, '-c', code], cwd=ROOT).returncode == 0


def test_paths_ur5_urdf_and_package_dirs():
    from imp_ros import paths
    urdf = paths.ur5_urdf_path()
    assert urdf.is_file() and urdf.name == 'ur5_robot.urdf'
    text = urdf.read_text()
    assert '<robot' in text
    assert len(re.findall(r'<joint[^>]*type="revolute"', text)) == 6
    dirs = paths.robot_package_dirs()
    assert dirs and all(isinstance(d, str) for d in dirs)
    assert (Path(dirs[0]) / 'example-robot-data' / 'robots').is_dir()


def test_paths_config_dir_and_repo_root():
    from imp_ros import paths
    assert paths.repo_root() == ROOT
    cfg = paths.config_dir()
    assert cfg.is_dir()
    assert cfg in (ROOT / 'config', _installed_share('imp_ros') / 'config')


def test_paths_scenario_lookup():
    from imp_ros import paths
    with pytest.raises(FileNotFoundError, match='Shipped scenarios'):
        paths.scenario_path('no_such_scenario_xyz')
    assert paths.scenario_path(str(ROOT / 'package.xml')) == ROOT / 'package.xml'
    for name in paths.shipped_scenarios():
        p = paths.scenario_path(name)
        assert p.is_file() and p.stem == name
        assert paths.scenario_path(name + '.yaml') == p


def test_installed_share_is_current():
    """share/imp_ros in the venv holds the marker, package.xml and a copy of config/."""
    share = _installed_share('imp_ros')
    hint = 'stale or missing install: run tools/bootstrap.sh'
    assert (share / 'package.xml').read_bytes() == (ROOT / 'package.xml').read_bytes(), hint
    marker = share.parent / 'ament_index' / 'resource_index' / 'packages' / 'imp_ros'
    assert marker.is_file(), hint
    src = {p.relative_to(ROOT / 'config'): p for p in (ROOT / 'config').rglob('*')
           if p.is_file() and '__pycache__' not in p.parts}
    dst = {p.relative_to(share / 'config'): p for p in (share / 'config').rglob('*') if p.is_file()}
    assert set(src) == set(dst), hint
    for rel, p in src.items():
        assert p.read_bytes() == dst[rel].read_bytes(), f'{rel}: {hint}'


# --- (d) package.xml lists every ROS package imp_ros imports -----------------------------

def _is_ros_module(top: str) -> bool:
    return top in ROS_MODULES or top.endswith(ROS_SUFFIXES)


def _ros_imports() -> dict[str, set[str]]:
    """ROS top-level module -> files under imp_ros/ that import it."""
    found: dict[str, set[str]] = {}
    for path in sorted((ROOT / 'imp_ros').rglob('*.py')):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                tops = [a.name.split('.')[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                tops = [node.module.split('.')[0]]
            else:
                continue
            for top in tops:
                if _is_ros_module(top):
                    found.setdefault(top, set()).add(str(path.relative_to(ROOT)))
    return found


def _package_xml():
    from catkin_pkg.package import parse_package
    return parse_package(str(ROOT / 'package.xml'))


def test_package_xml_parses():
    pkg = _package_xml()
    assert pkg.name == 'imp_ros'
    assert pkg.package_format == 3
    assert [e.content for e in pkg.exports if e.tagname == 'build_type'] == ['ament_python']
    from catkin_pkg.package import parse_package
    msgs = parse_package(str(ROOT / 'msg_defs' / 'package.xml'))
    assert msgs.name == 'imp_msgs'
    assert 'rosidl_interface_packages' in [g.name for g in msgs.member_of_groups]


def test_package_xml_declares_every_ros_import():
    declared = {d.name for d in _package_xml().exec_depends}
    missing = {m: sorted(files) for m, files in _ros_imports().items() if m not in declared}
    assert not missing, f'ROS packages imported but not an exec_depend in package.xml: {missing}'


def test_ros_import_scan_sees_paths_module():
    # paths.py imports ament_index_python: proves the scan looks inside functions too.
    assert 'ament_index_python' in _ros_imports()


# --- (e) console scripts point at modules that exist ------------------------------

def _console_scripts() -> dict[str, str]:
    tree = ast.parse((ROOT / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for k, v in zip(node.keys, node.values):
                if isinstance(k, ast.Constant) and k.value == 'console_scripts':
                    specs = ast.literal_eval(v)
                    return dict(tuple(x.strip() for x in s.split('=', 1)) for s in specs)
    raise AssertionError('no console_scripts in setup.py')


def test_console_scripts_declared():
    assert _console_scripts() == {
        'imp_fake_hardware': 'imp_ros.nodes.fake_hardware:main',
        'imp_controller': 'imp_ros.nodes.controller:main',
        'imp_planner': 'imp_ros.nodes.planner:main',
        'imp_recorder': 'imp_ros.nodes.recorder:main',
        'imp_driver_bridge': 'imp_ros.nodes.driver_bridge:main',
        'imp_understanding': 'imp_ros.nodes.understanding:main',
        'imp_replay': 'imp_ros.nodes.replay:main',
    }


@pytest.mark.parametrize('script', sorted(_console_scripts()))
def test_console_script_target_exists(script):
    module, func = _console_scripts()[script].split(':')
    path = ROOT.joinpath(*module.split('.')).with_suffix('.py')
    assert path.is_file(), f'{script}: {path.relative_to(ROOT)} does not exist'
    tree = ast.parse(path.read_text())
    defined = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))}
    defined |= {t.id for n in tree.body if isinstance(n, ast.Assign)
                for t in n.targets if isinstance(t, ast.Name)}
    defined |= {a.asname or a.name for n in tree.body if isinstance(n, ast.ImportFrom) for a in n.names}
    assert func in defined, f'{script}: {module} defines no {func}()'


def test_installed_entry_points_match_setup_py():
    eps = {ep.name: ep.value for ep in metadata.distribution('imp_ros').entry_points
           if ep.group == 'console_scripts'}
    assert eps == _console_scripts(), 'stale install: run tools/bootstrap.sh'


# --- pins ------------------------------------------------------------------------

def _pins(path: Path) -> dict[str, str]:
    pins = {}
    for line in path.read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        m = re.fullmatch(r'([A-Za-z0-9_.\-]+)==([^\s;]+)', line)
        assert m, f'{path.name}: not an == pin: {line!r}'
        pins[re.sub(r'[-_.]+', '-', m.group(1)).lower()] = m.group(2)
    return pins


def test_requirements_pinned_and_constrained():
    req = _pins(ROOT / 'requirements.txt')
    con = _pins(ROOT / 'constraints.txt')
    for name, version in req.items():
        assert con.get(name) == version, f'{name}: requirements {version}, constraints {con.get(name)}'


def test_venv_matches_constraints():
    con = _pins(ROOT / 'constraints.txt')
    wrong = {}
    for name, version in con.items():
        try:
            got = metadata.version(name)
        except metadata.PackageNotFoundError:
            got = None
        if got != version:
            wrong[name] = (version, got)
    assert not wrong, f'venv differs from constraints.txt (pinned, installed): {wrong}'
