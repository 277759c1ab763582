"""Every launch file parses (roslaunch's own loader and check: packages, executables, args),
and the bring-up composes what DESIGN §7 says: the nodes in a namespace, respawn as an arg,
the bag player with a clock, the live BumbleBee2 path, rviz; config/vehicle.yaml agrees with
the simulator's /tf_static; the BumbleBee2 helpers split the calibration and say what is missing."""
import glob
import math
import os
import subprocess
import sys

import pytest
import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, os.pardir, os.pardir))
sys.path.insert(0, os.path.join(REPO, 'src'))

from satloc import bumblebee2, vehicle  # noqa: E402

LAUNCH = os.path.join(REPO, 'launch')
FIXTURES = os.environ.get('SATLOC_FIXTURES', os.path.join(REPO, 'build', 'ws', 'build', 'satloc_fixtures'))
CHAIN = ('map_server', 'stereo_depth', 'visual_odometry', 'topview_builder', 'pf_localizer', 'cloud_mapper')
# The required args of each file (the others have defaults).
REQUIRED = {'localize.launch': ['map:=/tmp/bundle'], 'map_server.launch': ['map:=/tmp/bundle']}


def _why_no_roslaunch():
    try:
        import roslaunch  # noqa: F401
        import rospkg
        rospkg.RosPack().get_path('satloc')
    except Exception as e:  # ImportError, or satloc not on ROS_PACKAGE_PATH
        return 'roslaunch or the satloc package not found (source build/env.sh): %s' % e
    return None


needs_ros = pytest.mark.skipif(_why_no_roslaunch() is not None and not os.environ.get('SATLOC_STRICT_TESTS'),
                               reason=str(_why_no_roslaunch()))


def load(name, *args):
    import roslaunch.config
    return roslaunch.config.load_config_default([(os.path.join(LAUNCH, name), list(REQUIRED.get(name, [])) +
                                                  list(args))], None)


def nodes(config):
    return {n.namespace + n.name: n for n in config.nodes}


@needs_ros
@pytest.mark.parametrize('path', sorted(glob.glob(os.path.join(LAUNCH, '*.launch'))), ids=os.path.basename)
def test_every_launch_file_passes_roslaunch_check(path, monkeypatch):
    import roslaunch.rlutil
    # roslaunch-check's check (packages and their package.xml dependencies, executables, args);
    # like roslaunch-check, it reads the args from the command line
    monkeypatch.setattr(sys, 'argv', ['roslaunch-check'] + REQUIRED.get(os.path.basename(path), []))
    assert roslaunch.rlutil.check_roslaunch(path) is None
    assert load(os.path.basename(path)).nodes, 'starts no node'


@needs_ros
def test_localize_launch_runs_the_chain_in_its_namespace_with_respawn_as_an_arg():
    plain = nodes(load('localize.launch'))
    assert sorted(plain) == sorted(['/satloc/' + n for n in CHAIN] + ['/satloc/vehicle_tf', '/satloc/nodelet_manager'])
    assert not any(n.respawn for n in plain.values())
    # by default the image and cloud nodes are nodelets in one manager; nodelets:=false runs each alone
    for name in ('stereo_depth', 'visual_odometry', 'topview_builder', 'cloud_mapper'):
        assert (plain['/satloc/' + name].package, plain['/satloc/' + name].type) == ('nodelet', 'nodelet')
        assert plain['/satloc/' + name].args.split() == ['load', 'satloc/' + name, 'nodelet_manager']
    separate = nodes(load('localize.launch', 'nodelets:=false'))
    assert sorted(separate) == sorted(['/satloc/' + n for n in CHAIN] + ['/satloc/vehicle_tf'])
    assert all(n.package == 'satloc' for name, n in separate.items())
    respawning = nodes(load('localize.launch', 'respawn:=true', 'ns:=car1'))
    assert sorted(respawning) == sorted(['/car1/' + n for n in CHAIN] + ['/car1/vehicle_tf', '/car1/nodelet_manager'])
    assert all(n.respawn for n in respawning.values())
    config = load('localize.launch', 'init:=global', 'init_pose:=1.5, -2, 0.25', 'distance_max_m:=7.5')
    assert config.params['/satloc/pf_localizer/init_mode'].value == 'global'
    assert config.params['/satloc/pf_localizer/init_pose'].value == [1.5, -2, 0.25]
    assert config.params['/satloc/pf_localizer/distance_max_m'].value == 7.5
    assert config.params['/satloc/map_server/distance_max_m'].value == 7.5
    assert config.params['/satloc/map_server/map'].value == '/tmp/bundle'
    assert config.params['/use_sim_time'].value is False
    # the vehicle's static transforms come from config/vehicle.yaml
    assert len(config.params['/satloc/vehicle_tf/transforms'].value) == 2


@needs_ros
def test_localize_launch_plays_a_bag_with_its_clock_and_starts_rviz():
    config = load('localize.launch', 'bag:=/data/drive.bag', 'rviz:=true', 'rate:=0.5')
    n = nodes(config)
    player = n['/satloc/player']
    assert (player.package, player.type) == ('rosbag', 'play')
    assert player.args.split() == ['--clock', '--rate=0.5', '--delay=5.0', '/data/drive.bag']
    assert dict(player.remap_args) == {'clock': '/clock'}  # rosbag's clock is relative: not /satloc/clock
    assert config.params['/use_sim_time'].value is True  # default with a bag
    rviz = n['/satloc/rviz']
    assert rviz.args.split()[0] == '-d' and rviz.args.split()[1].endswith('rviz/satloc.rviz')
    assert os.path.isfile(rviz.args.split()[1])  # where $(find satloc) puts it, not only in the repo
    assert '/satloc/vo_path' in n
    assert '/satloc/rviz' not in nodes(load('localize.launch'))


@needs_ros
def test_live_path_starts_the_driver_and_rectifies_each_camera():
    n = nodes(load('localize.launch', 'live:=true'))
    driver = n['/satloc/bumblebee2_driver']
    remaps = dict(driver.remap_args)
    assert remaps['stereo_camera/left/image_raw'] == 'stereo/left/image_raw'
    for side in ('left', 'right'):
        ns = '/satloc/stereo/%s/' % side
        assert n[ns + 'rectify_manager'].args == 'manager'
        assert n[ns + 'debayer'].args.split()[:3] == ['load', 'image_proc/debayer', 'rectify_manager']
        rectify = n[ns + 'rectify']
        assert rectify.args.split()[:3] == ['load', 'image_proc/rectify', 'rectify_manager']
        assert dict(rectify.remap_args) == {'image_mono': 'image_color'}  # colour image_rect
    assert '/satloc/bumblebee2_driver' not in nodes(load('localize.launch', 'live:=true', 'driver:=false'))


@needs_ros
def test_demo_launch_is_the_demo_drive_with_rviz():
    n = nodes(load('demo.launch', 'dataset:=/d/demo'))
    assert n['/satloc/player'].args.split()[-1] == '/d/demo/drive.bag'
    assert '/satloc/rviz' in n
    assert n['/satloc/initial_pose'].args == '/d/demo/ground_truth.tum'
    assert '/satloc/initial_pose' not in nodes(load('demo.launch', 'dataset:=/d/demo', 'init:=global'))


def _same_rotation(q1, q2):
    return abs(abs(sum(a * b for a, b in zip(q1, q2))) - 1.0) < 1e-9


def test_quaternion_from_rpy_is_tf2s_convention():
    # yaw 90 deg: (0, 0, sin 45, cos 45); roll 90 deg: (sin 45, 0, 0, cos 45)
    s = math.sqrt(0.5)
    assert vehicle.quaternion_from_rpy(0, 0, math.pi / 2) == pytest.approx((0, 0, s, s))
    assert vehicle.quaternion_from_rpy(math.pi / 2, 0, 0) == pytest.approx((s, 0, 0, s))
    # the optical frame: z forward (= base x), x right (= base -y), y down (= base -z)
    assert _same_rotation(vehicle.quaternion_from_rpy(-math.pi / 2, 0, -math.pi / 2), (0.5, -0.5, 0.5, -0.5))


def test_vehicle_yaml_agrees_with_the_simulators_tf_static():
    with open(os.path.join(REPO, 'config', 'vehicle.yaml')) as f:
        ours = {c: (p, xyz, q) for p, c, xyz, q in vehicle.parse_transforms(yaml.safe_load(f))}
    bag = os.path.join(FIXTURES, 'ci_small', 'drive.bag')
    if not os.path.isfile(bag):
        if os.environ.get('SATLOC_STRICT_TESTS'):
            pytest.fail('no ci_small fixture at %s' % bag)
        pytest.skip('no ci_small fixture (catkin_make tests)')
    import rosbag
    with rosbag.Bag(bag) as b:
        static = [t for _, m, _ in b.read_messages(topics=['/tf_static']) for t in m.transforms]
    assert sorted(t.child_frame_id for t in static) == sorted(ours)
    for t in static:
        parent, xyz, q = ours[t.child_frame_id]
        assert parent == t.header.frame_id
        tr, r = t.transform.translation, t.transform.rotation
        assert xyz == pytest.approx((tr.x, tr.y, tr.z), abs=1e-9)
        assert _same_rotation(q, (r.x, r.y, r.z, r.w))


def test_vehicle_yaml_errors_name_the_entry():
    with pytest.raises(vehicle.VehicleError, match='non-empty list under "transforms"'):
        vehicle.parse_transforms({}, 'v.yaml')
    good = {'parent': 'base_link', 'child': 'cam', 'xyz': [0, 0, 1], 'rpy_deg': [0, 0, 0]}
    with pytest.raises(vehicle.VehicleError, match=r'transforms\[1\]: xyz must be a list of 3 finite numbers'):
        vehicle.parse_transforms({'transforms': [good, dict(good, child='b', xyz=[0, 1])]})
    with pytest.raises(vehicle.VehicleError, match=r'transforms\[0\]: parent must be a frame name without'):
        vehicle.parse_transforms({'transforms': [dict(good, parent='/base_link')]})
    with pytest.raises(vehicle.VehicleError, match='frame cam is the child of two transforms'):
        vehicle.parse_transforms({'transforms': [good, good]})


def test_bumblebee2_calibration_example_splits_into_camera_info_files(tmp_path):
    left, right = bumblebee2.split_calibration(os.path.join(REPO, 'config', 'bumblebee2.yaml'), str(tmp_path))
    assert left == 'file://' + str(tmp_path / 'bumblebee2_left.yaml')
    with open(right[len('file://'):]) as f:
        cam = yaml.safe_load(f)
    assert (cam['image_width'], cam['image_height']) == (1024, 768)
    assert bumblebee2.baseline_m(cam['projection_matrix']['data']) == pytest.approx(0.12)
    bad = tmp_path / 'bad.yaml'
    bad.write_text('left: {image_width: 10}\n')
    with pytest.raises(bumblebee2.CalibrationError, match='left misses image_height'):
        bumblebee2.split_calibration(str(bad), str(tmp_path))


def test_bumblebee2_driver_check_and_message(tmp_path):
    for code, expected in ((0, True), (1, False)):
        fake = tmp_path / ('rospack%d' % code)
        fake.write_text('#!/bin/sh\n[ "$1 $2" = "find camera1394stereo" ] && exit %d\nexit 3\n' % code)
        fake.chmod(0o755)
        assert bumblebee2.driver_installed(str(fake)) is expected
    assert bumblebee2.driver_installed(str(tmp_path / 'none')) is False
    text = bumblebee2.missing_driver_message('/satloc/')
    assert 'camera1394stereo driver is not installed' in text
    for topic in bumblebee2.EXPECTED_TOPICS:
        assert '/satloc/' + topic in text


@needs_ros
def test_bumblebee2_driver_without_camera1394stereo_says_what_to_install(tmp_path):
    """With the driver absent (as on Debian 12), the node prints the message and exits 1."""
    if bumblebee2.driver_installed():
        pytest.skip('camera1394stereo is installed here: the node would start the camera')
    env = dict(os.environ, ROS_MASTER_URI='http://127.0.0.1:1')  # it must not need a master to say this
    r = subprocess.run([sys.executable, os.path.join(REPO, 'scripts', 'bumblebee2_driver')], env=env,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1, r.stderr
    assert 'stereo/left/image_raw' in r.stdout + r.stderr


@needs_ros
def test_vo_path_draws_odometry_through_the_start_transform():
    """vo_path's compose(): map -> odom (yaw 90 deg, 10 m east) applied to an odom pose 1 m ahead."""
    import importlib.machinery
    import importlib.util
    from geometry_msgs.msg import Pose, Transform
    loader = importlib.machinery.SourceFileLoader('vo_path', os.path.join(REPO, 'scripts', 'vo_path'))
    spec = importlib.util.spec_from_loader('vo_path', loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    t = Transform()
    t.translation.x, t.rotation.z, t.rotation.w = 10.0, math.sin(math.pi / 4), math.cos(math.pi / 4)
    p = Pose()
    p.position.x, p.position.y, p.orientation.w = 1.0, 0.5, 1.0
    out = module.compose(t, p).pose
    assert (out.position.x, out.position.y, out.position.z) == pytest.approx((9.5, 1.0, 0.0))
    assert (out.orientation.z, out.orientation.w) == pytest.approx((math.sin(math.pi / 4), math.cos(math.pi / 4)))
