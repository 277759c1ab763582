"""Tests of the simulate tool: the ci_small dataset end to end, determinism, an OSM world,
texture richness for stereo and VO, and clear errors on bad worlds."""
import hashlib
import math
import os
import subprocess
import sys
import time

import cv2
import numpy as np
import pytest
import yaml

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHARED = os.environ.get('SATLOC_SHARED_DATA', os.path.join(REPO, '..', 'shared', 'data'))
sys.path.insert(0, os.path.join(REPO, 'src'))

from sim_marker import needs_sim  # noqa: E402


def run_simulate(*args, timeout=300):
    env = dict(os.environ, PYTHONPATH=os.path.join(REPO, 'src') + os.pathsep + os.environ.get('PYTHONPATH', ''))
    return subprocess.run(['/usr/bin/python3', os.path.join(REPO, 'scripts', 'simulate'), '--quiet', *args],
                          capture_output=True, text=True, env=env, timeout=timeout)


def write_world(folder, doc, name='world.yaml'):
    path = os.path.join(folder, name)
    with open(path, 'w') as f:
        yaml.safe_dump(doc, f)
    return path


TINY = {'seed': 3, 'roads': {'procedural': {'style': 'village', 'extent_m': [400, 400]}},
        'route': {'length_m': 40, 'speed_kph': {'mean': 40, 'min': 30, 'max': 50}},
        'camera': {'width': 256, 'height': 192, 'fx': 204.25, 'fy': 204.25, 'cx': 127.5, 'cy': 95.5,
                   'baseline_m': 0.12, 'height_m': 1.7, 'pitch_deg': 0.0},
        'satellite': {'margin_m': 20}, 'traffic': {'moving_per_km': 40, 'parked_per_km': 20}}


@pytest.fixture(scope='module')
def ci_small(tmp_path_factory):
    out = str(tmp_path_factory.mktemp('ci_small'))
    t0 = time.time()
    r = run_simulate('--preset', 'ci_small', '--out', out, '--json', timeout=900)
    assert r.returncode == 0, r.stderr
    import json
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    summary['wall_s'] = time.time() - t0
    return out, summary


# ----------------------------------------------------------------------------- ci_small

@needs_sim
def test_ci_small_dataset_is_complete_and_consistent(ci_small):
    import rosbag
    out, summary = ci_small
    print('ci_small: %d frames, %.0f m, generated in %.1f s (%.1f pairs/s)'
          % (summary['frames'], summary['distance_m'], summary['wall_s'], summary['pairs_per_s']))
    assert 180 <= summary['frames'] <= 240
    assert 280 <= summary['distance_m'] <= 310
    # 2x2 samples per pixel (the preset's sensor.supersample, against aliased outlines) made
    # it about 4x slower than one sample (34 s -> 172 s on a 2-core machine at load 6, and
    # over 300 s at load 12); the bound leaves room for a loaded CI host.
    assert summary['wall_s'] < 600
    world = yaml.safe_load(open(os.path.join(out, 'world.yaml')))
    assert world['seed'] == 7 and world['camera']['width'] == 512
    bag = rosbag.Bag(os.path.join(out, 'drive.bag'))
    info = bag.get_type_and_topic_info().topics
    n = summary['frames']
    for topic in ('stereo/left/image_rect', 'stereo/right/image_rect', 'stereo/left/camera_info',
                  'stereo/right/camera_info', 'ground_truth/odom'):
        assert info[topic].message_count == n, topic
    assert info['/tf_static'].message_count == 1
    assert bag.get_compression_info().compression == 'none'  # the default: readers skip lz4's cost
    right = next(m for _, m, _ in bag.read_messages(topics=['stereo/right/camera_info']))
    assert right.P[3] == pytest.approx(-408.5 * 0.12)
    left = next(m for _, m, _ in bag.read_messages(topics=['stereo/left/image_rect']))
    assert (left.width, left.height, left.encoding) == (512, 384, 'rgb8')
    assert left.header.stamp.to_sec() == pytest.approx(1.6e9)
    tf = next(m for _, m, _ in bag.read_messages(topics=['/tf_static']))
    mount = {t.child_frame_id: t.transform.translation for t in tf.transforms}
    assert mount['stereo_left_optical'].z == pytest.approx(1.7)
    assert mount['stereo_right_optical'].y == pytest.approx(-0.12)
    odom = [m for _, m, _ in bag.read_messages(topics=['ground_truth/odom'])]
    bag.close()
    tum = np.loadtxt(os.path.join(out, 'ground_truth.tum'))
    assert tum.shape == (n, 8)
    # (ground_truth.tum keeps 6 decimals: a pose a few cm from x = 0 differs by 5e-7 m)
    assert np.allclose(tum[:, 1], [m.pose.pose.position.x for m in odom], atol=1e-6)
    assert np.allclose(np.diff(tum[:, 0]), 0.1, atol=1e-5)
    # The recorded speed matches the motion between poses.
    step = np.hypot(*np.diff(tum[:, 1:3], axis=0).T) / 0.1
    assert np.median(np.abs(step - [m.twist.twist.linear.x for m in odom[1:]])) < 0.3


@needs_sim
def test_ci_small_gt_disparity_and_map_bundle(ci_small):
    from satloc.mapbundle import load_bundle
    from satloc.sim.pfm import read_pfm
    out, summary = ci_small
    files = sorted(f for f in os.listdir(os.path.join(out, 'gt_disparity')) if f.endswith('.pfm'))
    assert files[:3] == ['000000.pfm', '000010.pfm', '000020.pfm']
    assert len(files) == (summary['frames'] + 9) // 10
    disp = read_pfm(os.path.join(out, 'gt_disparity', files[0]))
    label = cv2.imread(os.path.join(out, 'gt_disparity', files[0].replace('.pfm', '_label.png')), -1)
    assert disp.shape == label.shape == (384, 512)
    assert set(np.unique(label)) <= {0, 1, 2, 3}
    assert np.all(disp[label == 3] == 0) and np.all(disp[label == 1] > 0)
    # Road at the bottom of the image is 3.6 m ahead: about B (v - cy) / h = 13.4 px.
    road_bottom = disp[-1][label[-1] == 1]
    assert np.median(road_bottom) == pytest.approx(0.12 * (383 - 191.5) / 1.7, rel=0.1)
    bundle = load_bundle(os.path.join(out, 'map'))
    assert bundle.resolution == 0.25 and bundle.road is not None
    # Every ground-truth pose lies on the road mask (the car drives in its lane).
    tum = np.loadtxt(os.path.join(out, 'ground_truth.tum'))
    u, v = bundle.map_to_pixel(tum[:, 1], tum[:, 2])
    on = bundle.road[np.round(v).astype(int), np.round(u).astype(int)]
    assert on.mean() > 0.99
    # The satellite's asphalt is grey where the roadside is green (grass).
    sat = bundle.satellite.astype(float)
    green = sat[:, :, 1] - 0.5 * (sat[:, :, 0] + sat[:, :, 2])
    assert abs(green[bundle.road].mean()) < 6
    assert green[~bundle.road].mean() > green[bundle.road].mean() + 6
    assert 0.02 < bundle.road.mean() < 0.5


# ----------------------------------------------------------------------------- determinism

def _digest(folder):
    import rosbag
    h = hashlib.sha256()
    with rosbag.Bag(os.path.join(folder, 'drive.bag')) as bag:
        for _, m, _ in bag.read_messages(topics=['stereo/left/image_rect', 'stereo/right/image_rect']):
            h.update(bytes(m.data))
    h.update(open(os.path.join(folder, 'map', 'satellite.png'), 'rb').read())
    h.update(open(os.path.join(folder, 'ground_truth.tum'), 'rb').read())
    return h.hexdigest()


@needs_sim
def test_same_world_and_seed_give_identical_output(tmp_path):
    world = write_world(str(tmp_path), TINY)
    digests = []
    for name, seed in (('a', '3'), ('b', '3'), ('c', '4')):
        r = run_simulate('--world', world, '--out', str(tmp_path / name), '--seed', seed, '--max-frames', '8')
        assert r.returncode == 0, r.stderr
        digests.append(_digest(str(tmp_path / name)))
    assert digests[0] == digests[1]
    assert digests[0] != digests[2]


@needs_sim
def test_bag_compression_changes_the_chunks_not_the_messages(tmp_path):
    import rosbag
    world = write_world(str(tmp_path), TINY)
    messages = {}
    for compression in ('none', 'lz4'):
        out = tmp_path / compression
        r = run_simulate('--world', world, '--out', str(out), '--max-frames', '3', '--bag-compression', compression)
        assert r.returncode == 0, r.stderr
        with rosbag.Bag(str(out / 'drive.bag')) as bag:
            assert bag.get_compression_info().compression == compression
            messages[compression] = [(topic, raw[1], t) for topic, raw, t in bag.read_messages(raw=True)]
    assert len(messages['none']) > 3 * 4
    assert messages['none'] == messages['lz4']


@needs_sim
def test_the_written_world_yaml_regenerates_the_same_dataset(tmp_path):
    doc = dict(TINY, roads={'source': 'trajectory', 'file': 'drive.tum'}, route={'length_m': 60})
    _write_tum(str(tmp_path / 'drive.tum'), np.c_[np.arange(0, 120, 1.0), 0.02 * np.arange(0, 120, 1.0) ** 1.5])
    r = run_simulate('--world', write_world(str(tmp_path), doc), '--out', str(tmp_path / 'a'), '--seed', '9',
                     '--max-frames', '4')
    assert r.returncode == 0, r.stderr
    again = tmp_path / 'elsewhere'
    again.mkdir()
    # The resolved world names its files by absolute path and carries the seed (9).
    resolved = yaml.safe_load(open(tmp_path / 'a' / 'world.yaml'))
    assert resolved['seed'] == 9 and os.path.isabs(resolved['roads']['file'])
    os.rename(str(tmp_path / 'a' / 'world.yaml'), str(again / 'world.yaml'))
    r = run_simulate('--world', str(again / 'world.yaml'), '--out', str(tmp_path / 'b'), '--max-frames', '4')
    assert r.returncode == 0, r.stderr
    assert _digest(str(tmp_path / 'a')) == _digest(str(tmp_path / 'b'))


# ----------------------------------------------------------------------------- OSM

@needs_sim
def test_osm_world_drives_on_its_roads(tmp_path):
    osm = os.path.join(SHARED, 'osm', 'small_area.osm')
    if not os.path.isfile(osm):
        pytest.skip('shared data missing: %s' % osm)
    import osmium
    from satloc.geo import LocalCartesian
    doc = dict(TINY, roads={'source': 'osm', 'file': osm}, route={'length_m': 120})
    r = run_simulate('--world', write_world(str(tmp_path), doc), '--out', str(tmp_path / 'd'), '--max-frames', '3')
    assert r.returncode == 0, r.stderr
    world = yaml.safe_load(open(tmp_path / 'd' / 'world.yaml'))
    origin = world['roads']['geo_origin']
    local = LocalCartesian(origin['lat'], origin['lon'])
    # The OSM ways, read independently of the simulator.
    ways = []

    class H(osmium.SimpleHandler):
        def way(self, w):
            if w.tags.get('highway') in ('residential', 'service', 'unclassified', 'tertiary', 'secondary',
                                         'primary', 'living_street', 'road', 'trunk', 'motorway'):
                ll = np.array([(n.location.lat, n.location.lon) for n in w.nodes])
                x, y, _ = local.forward(ll[:, 0], ll[:, 1])
                if len(ll) >= 2:
                    ways.append(np.c_[x, y])
    H().apply_file(osm, locations=True)
    tum = np.loadtxt(tmp_path / 'd' / 'ground_truth.tum')
    assert len(tum) >= 3

    def dist(p, line):
        a, b = line[:-1], line[1:]
        ab = b - a
        t = np.clip(np.sum((p - a) * ab, 1) / np.maximum(np.sum(ab * ab, 1), 1e-12), 0, 1)
        return np.min(np.hypot(*(a + t[:, None] * ab - p).T))
    # The whole route (not just the rendered frames): every pose within a lane of a way.
    from satloc.sim.builder import World
    from satloc.sim.config import load_world
    w = World(load_world(path=str(tmp_path / 'world.yaml')))
    poses = np.array([T[:2, 3] for T in w.poses])
    d = np.array([min(dist(p, line) for line in ways) for p in poses])
    assert len(poses) > 50 and np.max(d) < 3.5, np.max(d)
    assert w.poses[0][:2, 3] == pytest.approx(tum[0, 1:3])


# ----------------------------------------------------------------------------- texture

@needs_sim
@pytest.mark.parametrize('preset', ['paper_2km', 'ci_small'])
def test_images_are_rich_enough_for_stereo_and_vo(preset):
    """One 1024x768 BumbleBee2 frame: SGBM road density >= 80 %, >= 500 ORB features."""
    from satloc.sim.builder import World
    from satloc.sim.config import CAMERA_PRESETS, load_world
    from satloc.sim.simulate import render_pair
    world = load_world(preset=preset)
    world['camera'] = dict(CAMERA_PRESETS['bumblebee2'])
    w = World(world)
    w.exposure = np.ones(len(w.poses))
    left, right, depth, label = render_pair(w, 60)
    gl, gr = (cv2.cvtColor(i, cv2.COLOR_RGB2GRAY) for i in (left, right))
    sgbm = cv2.StereoSGBM_create(0, 64, 5, 8 * 25, 32 * 25, mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
    disp = sgbm.compute(gl, gr).astype(np.float32) / 16.0
    road = (label == 1) & (depth > 0)
    density = np.mean(disp[road] > 0)
    gt = 817.0 * 0.12 / depth[road & (disp > 0)]
    bad = np.mean(np.abs(disp[road & (disp > 0)] - gt) > 1.0)
    orb = len(cv2.ORB_create(nfeatures=5000).detect(gl, None))
    # The right image warped onto the left with the ground-truth disparity: on the road
    # the error is about the sensor noise alone (sigma 1.2 DN in each image gives a mean
    # absolute difference of 1.35 DN); a disparity 1 px off is clearly worse.
    fl, fr = gl.astype(np.float32), gr.astype(np.float32)
    gt_disp = np.where(depth > 0, 817.0 * 0.12 / np.maximum(depth, 1e-6), 0).astype(np.float32)
    u, v = np.meshgrid(np.arange(1024, dtype=np.float32), np.arange(768, dtype=np.float32))
    inside = road & (u - gt_disp - 1 >= 0)

    def warp_err(bias):
        warped = cv2.remap(fr, u - gt_disp - bias, v, cv2.INTER_LINEAR)
        return float(np.mean(np.abs(warped[inside] - fl[inside])))
    err, err1 = warp_err(0.0), warp_err(1.0)
    print('%s: SGBM road density %.1f %% (%.1f %% off by > 1 px), ORB %d, road warp error %.2f DN (1 px off %.2f)'
          % (preset, 100 * density, 100 * bad, orb, err, err1))
    assert density >= 0.80
    assert bad < 0.05
    assert orb >= 500
    assert err < 2.0 and err1 > 1.8 * err


REFERENCE_FRAMES = os.path.join(REPO, 'test', 'data', 'sim_reference_frames.npz')
# The drive the reference was drawn on (before issue 24 made drives feasible, which moved
# the poses and so the scenery and traffic drawn after them): the frame's pose, its moving
# cars, the statics and the sun, as the drive of commit 52a6868 made them.
REFERENCE_STATES = os.path.join(REPO, 'test', 'data', 'sim_reference_states.npz')


@needs_sim
@pytest.mark.parametrize('preset,frame', [('paper_2km', 700), ('ci_small', 150)])
def test_frames_match_the_reference_of_the_renderer_before_its_speed_ups(preset, frame, monkeypatch):
    """128x128 crops of the left image of a frame as the renderer drew it before the
    speed-ups of issue 3 (commit 6c818f2; near road, far road and horizon, trees and sky):
    the same images within the sensor noise (1.2 DN). Only the ground hit moved, by
    micrometres, which flips a textured pixel now and then (0.003 % of paper_2km's pixels
    by more than 3 DN), and on hilly ci_small (2x2 samples per pixel) rows at the horizon
    find ground with samples that the old Newton start missed and drew as sky (0.5 % of
    that crop's pixels by more than 3 DN). Depth and labels are unchanged. The reference
    has no cast shadows (issue 24 added them): rendered with lighting.shadows false."""
    from satloc.sim.builder import World
    from satloc.sim.config import load_world
    from satloc.sim.simulate import render_pair
    from satloc.sim import scenery
    ref, state = np.load(REFERENCE_FRAMES), np.load(REFERENCE_STATES)
    world = load_world(preset=preset)
    world['lighting']['shadows'] = False
    world['sensor']['exposure_ms'] = 0.0   # nor motion blur (issue 24)
    world['lighting']['sun_azimuth_deg'] = float(state[preset + '_sun_azimuth_deg'])
    monkeypatch.setattr(scenery, 'place_statics', lambda *args: (state[preset + '_statics'], []))
    w = World(world)
    w.poses[frame] = state[preset + '_pose']
    w.dynamic_rows = lambda k: state[preset + '_dynamic']
    w.exposure = np.ones(len(w.poses))
    left, _, depth, label = render_pair(w, frame)
    crops = sorted({k.rsplit('_', 1)[0] for k in ref.files if k.startswith('%s_%d_' % (preset, frame))})
    assert crops
    for name in crops:
        r, c = ref[name + '_origin']
        rgb = left[r:r + 128, c:c + 128].astype(np.float64)
        diff = np.abs(rgb - ref[name + '_rgb'])
        d_ref, d_new = ref[name + '_depth4'], depth[r:r + 128:4, c:c + 128:4]
        both = (d_ref > 0) & (d_new > 0)
        rel = np.abs(d_new[both] - d_ref[both]) / d_ref[both]
        agree = np.mean(label[r:r + 128, c:c + 128] == ref[name + '_label'])
        print('%s: mean |diff| %.3f DN, %.3f %% over 3 DN, depth rel %.1e max, labels %.3f %%'
              % (name, diff.mean(), 100 * np.mean(diff > 3), rel.max(), 100 * agree))
        assert diff.mean() < 0.2
        assert np.mean(diff > 3) < 0.01
        assert np.mean((d_ref > 0) != (d_new > 0)) < 0.005
        assert np.median(rel) < 1e-6 and np.mean(rel > 1e-4) < 0.005
        assert agree > 0.995


# ----------------------------------------------------------------------------- errors

def _expect_error(tmp_path, doc, *words, raw=None):
    path = str(tmp_path / 'bad.yaml')
    with open(path, 'w') as f:
        f.write(raw if raw is not None else yaml.safe_dump(doc))
    r = run_simulate('--world', path, '--out', str(tmp_path / 'out'))
    assert r.returncode == 2, r.stdout + r.stderr
    assert 'Traceback' not in r.stderr
    assert r.stderr.startswith('simulate: error: ')
    for word in words:
        assert word in r.stderr, r.stderr
    return r.stderr


def test_unknown_key_is_named(tmp_path):
    _expect_error(tmp_path, {'route': {'lenght_m': 100}}, 'bad.yaml', 'route.lenght_m', 'unknown key')


def test_wrong_type_is_named(tmp_path):
    _expect_error(tmp_path, {'traffic': {'moving_per_km': 'many'}}, 'traffic.moving_per_km', 'number')
    _expect_error(tmp_path, None, 'bad.yaml', raw='route: [1, 2\n')


def test_missing_road_file_is_named(tmp_path):
    _expect_error(tmp_path, {'roads': {'source': 'osm', 'file': 'nothere.osm'}}, 'roads.file', 'nothere.osm')


@needs_sim
def test_a_bag_that_cannot_be_written_is_named(tmp_path):
    """The bag is written by a process of its own (satloc.sim.writer): its error still
    reaches the command line as a message naming the file, with no traceback."""
    out = tmp_path / 'out'
    (out / 'drive.bag').mkdir(parents=True)   # a folder where the bag should go
    r = run_simulate('--world', write_world(str(tmp_path), TINY), '--out', str(out), '--max-frames', '3')
    assert r.returncode == 2, r.stdout + r.stderr
    assert 'Traceback' not in r.stderr
    assert r.stderr.startswith('simulate: error: ') and 'drive.bag' in r.stderr, r.stderr


@needs_sim
def test_osm_without_drivable_road_is_an_error(tmp_path):
    osm = tmp_path / 'paths.osm'
    osm.write_text('<?xml version="1.0"?>\n<osm version="0.6">\n'
                   '<node id="1" lat="48.1" lon="10.0"/><node id="2" lat="48.101" lon="10.0"/>\n'
                   '<way id="5"><nd ref="1"/><nd ref="2"/><tag k="highway" v="footway"/></way>\n</osm>\n')
    _expect_error(tmp_path, {'roads': {'source': 'osm', 'file': 'paths.osm'}}, 'paths.osm', 'no drivable road')


@needs_sim
def test_route_longer_than_the_network_is_an_error(tmp_path):
    osm = os.path.join(SHARED, 'osm', 'small_area.osm')
    if not os.path.isfile(osm):
        pytest.skip('shared data missing: %s' % osm)
    _expect_error(tmp_path, {'roads': {'source': 'osm', 'file': osm}, 'route': {'length_m': 50000}},
                  'route.length_m', 'longer than the road network')


def test_pfm_round_trip_is_exact_and_bottom_to_top(tmp_path):
    from satloc.sim.pfm import read_pfm, write_pfm
    img = np.arange(12, dtype=np.float32).reshape(3, 4) * 0.5
    write_pfm(str(tmp_path / 'a.pfm'), img)
    raw = open(tmp_path / 'a.pfm', 'rb').read()
    assert raw.startswith(b'Pf\n4 3\n-1.0\n')
    # The first stored row is the bottom one (PFM spec), little-endian.
    assert np.frombuffer(raw[len(b'Pf\n4 3\n-1.0\n'):][:16], '<f4').tolist() == img[2].tolist()
    assert np.array_equal(read_pfm(str(tmp_path / 'a.pfm')), img)


# ----------------------------------------------------------------------------- other sources

@needs_sim
def test_geojson_world_drives_on_the_spacenet_roads(tmp_path):
    gj = os.path.join(SHARED, 'spacenet_vegas_img0', 'AOI_2_Vegas_img0.geojson')
    if not os.path.isfile(gj):
        pytest.skip('shared data missing: %s' % gj)
    from satloc.mapbundle import load_bundle
    doc = dict(TINY, roads={'source': 'geojson', 'file': gj}, route={'length_m': 100})
    r = run_simulate('--world', write_world(str(tmp_path), doc), '--out', str(tmp_path / 'd'), '--max-frames', '3')
    assert r.returncode == 0, r.stderr
    world = yaml.safe_load(open(tmp_path / 'd' / 'world.yaml'))
    # The geo origin is the centre of the GeoJSON's bounds (lon -115.1706..-115.1671).
    assert -115.1706 < world['roads']['geo_origin']['lon'] < -115.1671
    bundle = load_bundle(str(tmp_path / 'd' / 'map'))
    lat, lon = bundle.map_to_geo(*bundle.pixel_to_map(0, 0))[:2]
    assert 36.23 < lat < 36.25 and -115.18 < lon < -115.16


@needs_sim
def test_trajectory_world_builds_its_road_under_the_kitti_drive(tmp_path):
    poses = os.path.join(SHARED, 'kitti00_poses', 'KITTI_00_gt.txt')
    if not os.path.isfile(poses):
        pytest.skip('shared data missing: %s' % poses)
    # A relative path resolves against the world file's folder.
    os.symlink(poses, str(tmp_path / 'kitti.txt'))
    doc = dict(TINY, roads={'source': 'trajectory', 'file': 'kitti.txt'}, route={'length_m': 200})
    r = run_simulate('--world', write_world(str(tmp_path), doc), '--out', str(tmp_path / 'd'), '--max-frames', '3')
    assert r.returncode == 0, r.stderr
    from satloc.sim.builder import World
    from satloc.sim.config import load_world
    w = World(load_world(path=str(tmp_path / 'world.yaml')))
    kitti = np.loadtxt(poses)[:, [3, 11]]
    xy = np.array([T[:2, 3] for T in w.poses])
    # The car drives where the KITTI car drove (its lane is built on the recorded path).
    d = np.array([np.min(np.hypot(*(kitti - p).T)) for p in xy])
    assert np.max(d) < 1.5, np.max(d)
    assert np.hypot(*(xy[-1] - xy[0])) > 100


@needs_sim
def test_raw_images_rectify_back_onto_the_rectified_render(tmp_path):
    import rosbag
    world = write_world(str(tmp_path), TINY)
    for name, extra in (('rect', ()), ('raw', ('--raw',))):
        r = run_simulate('--world', world, '--out', str(tmp_path / name), '--max-frames', '1', *extra)
        assert r.returncode == 0, r.stderr

    def first(folder, topic):
        with rosbag.Bag(str(tmp_path / folder / 'drive.bag')) as bag:
            return next(m for _, m, _ in bag.read_messages(topics=[topic]))
    rect_msg = first('rect', 'stereo/left/image_rect')
    raw_msg, info = first('raw', 'stereo/left/image_raw'), first('raw', 'stereo/left/camera_info')
    rect = np.frombuffer(rect_msg.data, np.uint8).reshape(192, 256, 3).astype(float)
    raw = np.frombuffer(raw_msg.data, np.uint8).reshape(192, 256, 3)
    assert info.D[0] < 0 and len(info.D) == 5
    K, P = np.array(info.K).reshape(3, 3), np.array(info.P).reshape(3, 4)[:, :3]
    # What stereo_image_proc does: undistort and rectify with the camera_info.
    mx, my = cv2.initUndistortRectifyMap(K, np.array(info.D), np.array(info.R).reshape(3, 3), P, (256, 192),
                                         cv2.CV_32FC1)
    back = cv2.remap(raw, mx, my, cv2.INTER_LINEAR).astype(float)
    inner = (slice(20, 172), slice(20, 236))
    err = np.mean(np.abs(back[inner] - rect[inner]))
    unrectified = np.mean(np.abs(raw.astype(float)[inner] - rect[inner]))
    print('raw -> rectified: %.2f DN (raw as is: %.2f DN)' % (err, unrectified))
    assert err < 4.5
    assert unrectified > 1.5 * err
    # The ground truth of the raw dataset is that of the rectified geometry.
    from satloc.sim.pfm import read_pfm
    a = read_pfm(str(tmp_path / 'raw' / 'gt_disparity' / '000000.pfm'))
    b = read_pfm(str(tmp_path / 'rect' / 'gt_disparity' / '000000.pfm'))
    # Below the horizon band (far hills, where the ray-terrain solution depends on where
    # Newton's method starts) the two agree.
    assert np.mean(np.abs(a[100:] - b[100:]) > 1e-3) < 1e-3


@needs_sim
def test_orthophoto_world_drapes_the_real_vegas_tile(tmp_path):
    base = os.path.join(SHARED, 'spacenet_vegas_img0')
    tif, gj = (os.path.join(base, f) for f in ('RGB-PanSharpen_AOI_2_Vegas_img0.tif', 'AOI_2_Vegas_img0.geojson'))
    if not (os.path.isfile(tif) and os.path.isfile(gj)):
        pytest.skip('shared data missing: %s' % base)
    from satloc.geotiff import import_geotiff
    from satloc.mapbundle import load_bundle
    doc = dict(TINY, roads={'source': 'geojson', 'file': gj}, orthophoto=tif, route={'length_m': 60},
               satellite={'misregistration_m': 0.0, 'margin_m': 30}, terrain={'hill_amplitude_m': 0},
               scenery={'trees_per_km': 0, 'buildings_per_km': 0, 'poles_per_km': 0, 'bushes_per_km': 0},
               traffic={'moving_per_km': 0, 'parked_per_km': 0})
    r = run_simulate('--world', write_world(str(tmp_path), doc), '--out', str(tmp_path / 'd'), '--max-frames', '2')
    assert r.returncode == 0, r.stderr
    bundle = load_bundle(str(tmp_path / 'd' / 'map'))
    world = yaml.safe_load(open(tmp_path / 'd' / 'world.yaml'))
    geo = (world['roads']['geo_origin']['lat'], world['roads']['geo_origin']['lon'], 0.0)
    photo = import_geotiff(tif, bundle.resolution, geo_origin=geo)
    # The same map pixel in both: offsets of the two grids in whole pixels.
    dc = int(round((bundle.origin[0] - photo.origin[0]) / bundle.resolution))
    top = int(round((photo.origin[1] + photo.rgb.shape[0] * bundle.resolution
                     - (bundle.origin[1] + bundle.height * bundle.resolution)) / bundle.resolution))
    a = bundle.satellite.mean(axis=2)
    b = np.full(a.shape, np.nan)
    rows = np.arange(bundle.height) + top
    cols = np.arange(bundle.width) + dc
    ok_r = (rows >= 0) & (rows < photo.rgb.shape[0])
    ok_c = (cols >= 0) & (cols < photo.rgb.shape[1])
    b[np.ix_(ok_r, ok_c)] = photo.rgb[np.ix_(rows[ok_r], cols[ok_c])].mean(axis=2)
    m = np.isfinite(b)
    assert m.mean() > 0.3
    corr = np.corrcoef(a[m], b[m])[0, 1]
    shifted = np.corrcoef(np.roll(a, 12, axis=1)[m], b[m])[0, 1]
    print('satellite vs orthophoto: correlation %.2f (3 m off: %.2f)' % (corr, shifted))
    assert corr > 0.8 and shifted < corr - 0.2


@needs_sim
def test_satellite_patches_overlap_with_small_unknown_offsets(tmp_path):
    doc = dict(TINY, satellite={'patches': True, 'margin_m': 90})
    r = run_simulate('--world', write_world(str(tmp_path), doc), '--out', str(tmp_path / 'd'), '--max-frames', '1')
    assert r.returncode == 0, r.stderr
    folder = tmp_path / 'd' / 'satellite_patches'
    index = yaml.safe_load(open(folder / 'index.yaml'))
    truth = {p['file']: p for p in yaml.safe_load(open(folder / 'truth.yaml'))['patches']}
    sat = cv2.imread(str(tmp_path / 'd' / 'map' / 'satellite.png'))
    from satloc.mapbundle import load_bundle
    bundle = load_bundle(str(tmp_path / 'd' / 'map'))
    assert len(index['patches']) >= 4
    for p in index['patches']:
        img = cv2.imread(str(folder / p['file']))
        t = truth[p['file']]
        assert img.shape == (640, 640, 3)
        assert np.array_equal(img, sat[t['row']:t['row'] + 640, t['col']:t['col'] + 640])
        # The nominal centre is within the jitter (6 px) of the true centre.
        u, v = bundle.map_to_pixel(*bundle.geo_to_map(p['centre']['lat'], p['centre']['lon']))
        assert abs(u - (t['col'] + 320 - 0.5)) <= 6.6 and abs(v - (t['row'] + 320 - 0.5)) <= 6.6


@needs_sim
def test_gps_fixes_scatter_around_the_ground_truth(tmp_path):
    import rosbag
    from satloc.geo import LocalCartesian
    doc = dict(TINY, gps={'enabled': True, 'rate_hz': 1, 'sigma_m': 3.0, 'outage_fraction': 0.0})
    r = run_simulate('--world', write_world(str(tmp_path), doc), '--out', str(tmp_path / 'd'), '--max-frames', '25')
    assert r.returncode == 0, r.stderr
    world = yaml.safe_load(open(tmp_path / 'd' / 'world.yaml'))
    local = LocalCartesian(world['roads']['geo_origin']['lat'], world['roads']['geo_origin']['lon'])
    tum = np.loadtxt(tmp_path / 'd' / 'ground_truth.tum')
    with rosbag.Bag(str(tmp_path / 'd' / 'drive.bag')) as bag:
        fixes = [m for _, m, _ in bag.read_messages(topics=['gps/fix'])]
    assert len(fixes) == 3   # frames 0, 10 and 20 at 1 Hz
    for m in fixes:
        k = int(np.argmin(np.abs(tum[:, 0] - m.header.stamp.to_sec())))
        x, y, _ = local.forward(m.latitude, m.longitude, m.altitude)
        assert np.hypot(x - tum[k, 1], y - tum[k, 2]) < 4 * 3.0 * 1.5
        assert m.position_covariance[0] == pytest.approx(9.0)
    labels = yaml.safe_load(open(tmp_path / 'd' / 'gt_disparity' / 'labels.yaml'))
    assert labels['labels'][1] == 'road'


def test_reference_world_documents_every_key():
    from satloc.sim.config import DEFAULTS, PRESET_DIR, load_world

    def keys(d, prefix=''):
        for k, v in d.items():
            yield prefix + k
            if isinstance(v, dict) and k != 'camera':
                yield from keys(v, prefix + k + '.')
    path = os.path.join(PRESET_DIR, 'reference_world.yaml')
    doc = yaml.safe_load(open(path))
    assert set(keys(doc)) == set(keys(DEFAULTS))
    world = load_world(path=path)
    assert world['camera']['fx'] == 817.0 and world['route']['length_m'] == 2000
    for preset in ('ci_small', 'demo', 'paper_2km', 'urban'):
        assert load_world(preset=preset)['seed'] > 0


@needs_sim
def test_bz2_osm_network_is_read_with_its_lane_widths():
    osm = os.path.join(SHARED, 'osm', 'West-Oakland.osm.bz2')
    if not os.path.isfile(osm):
        pytest.skip('shared data missing: %s' % osm)
    from satloc.sim import network
    from satloc.sim.builder import to_map
    from satloc.sim.config import DEFAULTS
    import copy
    world = copy.deepcopy(DEFAULTS)
    world['roads'].update(source='osm', file=osm)
    net, origin = network.osm_network(world, np.random.default_rng(1), to_map)
    assert len(net.edges) >= 31            # 31 highway ways, split at junctions
    assert 37.7 < origin['lat'] < 37.9 and -122.4 < origin['lon'] < -122.2
    widths = {round(e['width'], 1) for e in net.edges}
    assert min(widths) >= 2.5 and max(widths) <= 30
    # Junctions: some nodes join three or more edges.
    assert max(net.degree(n) for n in range(len(net.nodes))) >= 3


@needs_sim
@pytest.mark.parametrize('preset', ['ci_small', 'urban'])
def test_no_car_stands_or_drives_where_the_ego_car_is(preset):
    from satloc.sim.builder import World
    from satloc.sim.config import load_world
    w = World(load_world(preset=preset))
    ego = np.array([T[:2, 3] for T in w.poses])
    parked = np.array([(x, y) for x, y, _, _ in w.parked]).reshape(-1, 2)
    if len(parked):
        gap = min(np.min(np.hypot(*(ego - p).T)) for p in parked)
        assert gap > 1.9, gap   # two half widths (0.9 m) plus a margin
    closest = min(np.min(np.hypot(*(w.dynamic_rows(k)[:, 1:3] - ego[k]).T))
                  for k in range(0, len(ego), 3) if len(w.dynamic_rows(k)))
    assert closest > 2.0, closest


# ----------------------------------------------------------------------------- the drive

def _stands_still(speed):
    """Lengths (frames) of the runs where the car stands still."""
    still = np.r_[0, (np.abs(speed) < 1e-6).astype(int), 0]
    d = np.diff(still)
    return np.flatnonzero(d == -1) - np.flatnonzero(d == 1)


@needs_sim
def test_paper_2km_is_the_papers_drive():
    from satloc.sim.builder import World
    from satloc.sim.config import load_world
    w = World(load_world(preset='paper_2km'))
    xy = np.array([T[:2, 3] for T in w.poses])
    length = float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))
    kph = 3.6 * length / w.times[-1]
    print('paper_2km: %d frames, %.0f m, %.1f km/h' % (len(w.poses), length, kph))
    assert 1500 <= len(w.poses) <= 1660           # the paper's 1580 frames at 10 Hz
    assert 1900 <= length <= 2200 and 45 <= kph <= 51
    assert np.allclose(np.diff(w.times), 0.1)
    assert len(w.traffic.cars) >= 8               # moving cars


@needs_sim
@pytest.mark.parametrize('preset', ['urban', 'demo'])
def test_the_car_stops_and_accelerates_within_bounds(preset):
    from satloc.sim.builder import World
    from satloc.sim.config import load_world
    w = World(load_world(preset=preset))
    accel = np.gradient(w.speed, w.times)
    stops = _stands_still(w.speed)
    print('%s: stops of %s frames, acceleration %.2f..%.2f m/s^2' % (preset, list(stops), accel.min(), accel.max()))
    # Each stop lasts the dwell (2-5 s at 10 Hz) with the car at rest, not creeping.
    assert len(stops) >= 1 and np.all((stops >= 20) & (stops <= 51))
    # The profile's limits: route.LONG_SHARE (60 %) of vehicle.max_accel_mps2 (2.5) up and of
    # max_decel_mps2 (4) down, and it does use them (it accelerates and brakes that firmly).
    from satloc.sim.route import LONG_SHARE
    up = LONG_SHARE * w.world['vehicle']['max_accel_mps2']
    down = LONG_SHARE * w.world['vehicle']['max_decel_mps2']
    assert up == pytest.approx(1.5) and down == pytest.approx(2.4)
    assert accel.max() <= up + 0.05 and accel.min() >= -down - 0.05
    assert accel.max() > 0.8 * up and accel.min() < -0.8 * down
    # The speed is continuous: no jump of more than 2.4 m/s^2 * 0.1 s between frames.
    assert np.max(np.abs(np.diff(w.speed))) <= down * 0.1 + 1e-6


# ----------------------------------------------------------------------------- more sources

ROADS_OSM = '''<?xml version="1.0"?>
<osm version="0.6">
 <node id="1" version="1" lat="48.1000" lon="10.0000"/>
 <node id="2" version="1" lat="48.1000" lon="10.0030"/>
 <node id="3" version="1" lat="48.1020" lon="10.0030"/>
 <node id="4" version="1" lat="48.0990" lon="10.0030"/>
 <node id="5" version="1" lat="48.1020" lon="10.0000"/>
 <node id="6" version="1" lat="48.1010" lon="10.0000"/>
 <way id="10" version="1"><nd ref="1"/><nd ref="2"/><tag k="highway" v="residential"/><tag k="lanes" v="3"/></way>
 <way id="11" version="1"><nd ref="2"/><nd ref="3"/><tag k="highway" v="primary"/><tag k="width" v="9.5"/></way>
 <way id="12" version="1"><nd ref="2"/><nd ref="4"/><tag k="highway" v="service"/></way>
 <way id="13" version="1"><nd ref="3"/><nd ref="5"/><tag k="highway" v="footway"/></way>
 <way id="14" version="1"><nd ref="5"/><nd ref="6"/><tag k="highway" v="tertiary"/><tag k="width" v="6 m"/></way>
</osm>
'''


@needs_sim
def test_osm_xml_and_pbf_give_the_widths_of_their_tags(tmp_path):
    import osmium
    from satloc.sim import network
    from satloc.sim.builder import to_map
    from satloc.sim.config import DEFAULTS
    import copy
    xml = tmp_path / 'roads.osm'
    xml.write_text(ROADS_OSM)
    pbf = tmp_path / 'roads.osm.pbf'

    class Copy(osmium.SimpleHandler):
        def __init__(self, writer):
            super().__init__()
            self.writer = writer

        def node(self, n):
            self.writer.add_node(n)

        def way(self, w):
            self.writer.add_way(w)
    writer = osmium.SimpleWriter(str(pbf))
    Copy(writer).apply_file(str(xml))
    writer.close()
    assert b'OSMHeader' in pbf.read_bytes()[:32]
    widths = {}
    for path in (xml, pbf):
        world = copy.deepcopy(DEFAULTS)
        world['roads'].update(source='osm', file=str(path))
        net, origin = network.osm_network(world, np.random.default_rng(1), to_map)
        # Way 13 is a footway: not drivable. Each edge is identified by its length.
        lengths = sorted((round(network._length(e['points'])), e['width'], e['lanes']) for e in net.edges)
        widths[path.suffix] = lengths
        assert origin['lat'] == pytest.approx(48.1005) and origin['lon'] == pytest.approx(10.0015)
    assert widths['.osm'] == widths['.pbf']
    # 3 lanes x 3.5 m; width=9.5; service = 1 lane, 3.5 m; "6 m" = 6.0 (lengths in metres).
    assert widths['.osm'] == [(111, 3.5, 1), (111, 6.0, 2), (222, 9.5, 2), (223, 10.5, 3)]


def _write_tum(path, xy):
    with open(path, 'w') as f:
        f.write('# timestamp x y z qx qy qz qw\n')
        for i, (x, y) in enumerate(xy):
            f.write('%.2f %.3f %.3f 0 0 0 0 1\n' % (100.0 + 0.1 * i, x, y))


@needs_sim
def test_tum_trajectory_world_drives_along_the_recording(tmp_path):
    # 150 m east, then a left quarter circle of 80 m radius.
    straight = np.c_[np.arange(0, 150, 1.0), np.zeros(150)]
    a = np.linspace(0, math.pi / 2, 126)
    arc = np.c_[150 + 80 * np.sin(a), 80 - 80 * np.cos(a)]
    recorded = np.vstack([straight, arc])
    _write_tum(str(tmp_path / 'drive.tum'), recorded)
    doc = dict(TINY, roads={'source': 'trajectory', 'file': 'drive.tum'}, route={'length_m': 240})
    write_world(str(tmp_path), doc)
    from satloc.sim.builder import World
    from satloc.sim.config import load_world
    w = World(load_world(path=str(tmp_path / 'world.yaml')))
    xy = np.array([T[:2, 3] for T in w.poses])
    dense = np.vstack([np.c_[np.interp(np.arange(0, 149, 0.1), np.arange(150), straight[:, 0]), np.zeros(1490)],
                       np.c_[150 + 80 * np.sin(np.linspace(0, math.pi / 2, 2000)),
                             80 - 80 * np.cos(np.linspace(0, math.pi / 2, 2000))]])
    d = np.array([np.min(np.hypot(*(dense - p).T)) for p in xy])
    assert np.max(d) < 1.0, np.max(d)
    # It turns left with the recording: the heading goes from east towards north.
    yaw = [math.atan2(T[1, 0], T[0, 0]) for T in w.poses]
    assert abs(yaw[0]) < 0.1 and yaw[-1] > 0.8
    assert float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) == pytest.approx(240, abs=5)


@needs_sim
def test_one_band_16_bit_utm_orthophoto_is_draped_in_place(tmp_path):
    from osgeo import gdal, osr
    from satloc.mapbundle import load_bundle
    from satloc.sim.builder import World
    from satloc.sim.config import load_world
    doc = dict(TINY, satellite={'misregistration_m': 0.0, 'margin_m': 30}, terrain={'hill_amplitude_m': 0},
               scenery={'trees_per_km': 0, 'buildings_per_km': 0, 'poles_per_km': 0, 'bushes_per_km': 0},
               traffic={'moving_per_km': 0, 'parked_per_km': 0})
    # Where the map will be (the orthophoto does not change the network or the route).
    w = World(load_world(path=write_world(str(tmp_path), doc, 'plain.yaml')))
    cx = w.sat_origin[0] + 0.5 * w.sat_size[0] * 0.25
    cy = w.sat_origin[1] + 0.5 * w.sat_size[1] * 0.25
    # A UTM (zone 18N) tile around the map: a grey ramp with a bright 12 m square whose
    # centre is 8 m east and 6 m north of the map's centre.
    wgs, utm = osr.SpatialReference(), osr.SpatialReference()
    wgs.ImportFromEPSG(4326)
    utm.ImportFromEPSG(32618)
    for s in (wgs, utm):
        s.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    from satloc.geo import LocalCartesian
    lat, lon, _ = LocalCartesian(40.52, -74.46).reverse(cx + 8, cy + 6, 0.0)
    e0, n0, _ = osr.CoordinateTransformation(wgs, utm).TransformPoint(lon, lat)
    size, res = 400, 0.5
    ramp = np.tile(np.linspace(6000, 16000, size), (size, 1))
    ramp[size // 2 - 12:size // 2 + 12, size // 2 - 12:size // 2 + 12] = 60000
    tif = str(tmp_path / 'ortho_utm.tif')
    ds = gdal.GetDriverByName('GTiff').Create(tif, size, size, 1, gdal.GDT_UInt16)
    ds.SetGeoTransform((e0 - size / 2 * res, res, 0, n0 + size / 2 * res, 0, -res))
    ds.SetProjection(utm.ExportToWkt())
    ds.GetRasterBand(1).WriteArray(ramp.astype(np.uint16))
    ds = None
    doc['orthophoto'] = 'ortho_utm.tif'
    r = run_simulate('--world', write_world(str(tmp_path), doc), '--out', str(tmp_path / 'd'), '--max-frames', '1')
    assert r.returncode == 0, r.stderr
    bundle = load_bundle(str(tmp_path / 'd' / 'map'))
    grey = bundle.satellite.mean(axis=2)
    bright = grey > 0.5 * (grey.max() + np.median(grey))
    rows, cols = np.nonzero(bright)
    x, y = bundle.pixel_to_map(cols.mean(), rows.mean())
    area = bright.sum() * bundle.resolution ** 2
    print('bright square: centre (%.2f, %.2f) m off, %.0f m^2' % (x - cx - 8, y - cy - 6, area))
    assert abs(x - (cx + 8)) < 0.5 and abs(y - (cy + 6)) < 0.5
    assert 120 < area < 170   # 144 m^2
    # The ramp runs west to east (darker west): the ramp survives the draping.
    quarter = grey.shape[1] // 4
    assert np.mean(grey[:, :quarter]) + 10 < np.mean(grey[:, -quarter:])


@needs_sim
def test_the_drives_size_is_foreseen_and_a_full_disk_is_refused_by_name(ci_small, tmp_path):
    """simulate refuses, before rendering, a drive that its disk cannot hold (a sweep's 5 km
    drive at 20 Hz is tens of GB), with a message naming the folder and the sizes; its size
    estimate matches what ci_small really wrote."""
    from satloc.sim.config import WorldError
    from satloc.sim.simulate import MIN_FREE_BYTES, check_disk, drive_bytes
    import pathlib
    import shutil
    ci_small = pathlib.Path(ci_small[0])
    world = yaml.safe_load((ci_small / 'world.yaml').read_text())
    frames = len((ci_small / 'ground_truth.tum').read_text().split('\n')) - 1
    written = os.path.getsize(ci_small / 'drive.bag') + sum(
        os.path.getsize(p) for p in (ci_small / 'gt_disparity').iterdir())
    foreseen = drive_bytes(world['camera'], frames, int(world['gt_disparity_every']))
    assert 0.8 * written <= foreseen <= 1.25 * written, (foreseen, written)
    free = shutil.disk_usage(str(tmp_path)).free
    check_disk(str(tmp_path), max(0, free - MIN_FREE_BYTES - 10 ** 8), 'a small drive')  # fits
    with pytest.raises(WorldError) as e:
        check_disk(str(tmp_path), free, 'the drive (9 frames of 10x10)')
    message = str(e.value)
    assert 'the drive (9 frames of 10x10) needs about' in message and str(tmp_path) in message
    assert 'GB free' in message
