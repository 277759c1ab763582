"""The fault suite's catalogue: every fault, what it injects, and what must come of it.

Each Case runs one localize on a drive (ci_small unless it says otherwise) at rate 1, with its
injector rewriting the frames or acting on the chain (satloc.faults.injectors). The outcome
the suite asserts for every case (satloc.faults.runner.judge):
- message: a line of the nodes' output (or of localize's error) matches `message`, which
  names the cause;
- no crash: no process died but the one the case kills (roslaunch's "process has died");
- recovery: recover_s after the fault, pf/pose answers at least ANSWERED_SHARE of the frames,
  within ERROR_M of the truth, and the last pose is within ERROR_M;
- nothing lost: the result files of the run are whole and parse.
A case that expects the run to fail (expect_error) asserts the error's text instead.
"""
import dataclasses

from satloc.faults import injectors as inj

ERROR_M = 3.0          # the ci_small rostest's bound on the final error (issue 8)
ANSWERED_SHARE = 0.8   # of the frames after recovery that must get a pf/pose at rate 1


@dataclasses.dataclass
class Case:
    name: str
    group: str
    what: str
    make: object                     # () -> Injector
    message: str = None              # regex a nodes' line must match; None: nothing need be said
    recover_s: float = 2.0           # s after the fault before the estimate must be good again
    error_m: float = ERROR_M
    kills: str = None                # the node that the case kills, or that must refuse to run
    exit_code: int = -9              # ... and how it ends (-9: kill -9; 1: a clean refusal)
    map_timeout_s: float = 60.0      # how long localize waits for the map
    nodelets: bool = True
    respawn: bool = False
    config: object = None            # localize --config: {node: {param: value}}, or a file of the repository
    rate: float = 1.0                # localize --rate; None: --lockstep
    expect_error: str = None         # regex of localize's error when the run must fail cleanly
    quick: bool = False              # in make test's subset
    dataset: str = 'ci_small'
    use_sim_time: bool = False       # the chain on /clock, which the playback publishes


def _w(first=60, n=10):
    return dict(first=first, last=first + n)


CASES = [
    # 1. Sensors
    Case('drop_1', 'sensors', '1 frame dropped', lambda: inj.Drop(**_w(60, 1))),
    Case('drop_20', 'sensors', '20 frames dropped (2 s)', lambda: inj.Drop(**_w(60, 20)),
         message=r'visual_odometry: time jumped by 2\.1', quick=True),
    Case('duplicate', 'sensors', '10 frames each sent twice, same stamp', lambda: inj.Duplicate(**_w()),
         message=r'visual_odometry: a second pair stamped .* \(a duplicate\)'),
    Case('frozen', 'sensors', '10 frames carry the images of the frame before them', lambda: inj.Freeze(**_w()),
         message=r'visual_odometry: .* the very pixels of the last one \(a frozen camera\?\)'),
    Case('out_of_order', 'sensors', '10 frames swapped in pairs (stamps go back 0.1 s)',
         lambda: inj.Reorder(**_w()), message=r'visual_odometry: .* older than the last one \(out of order\)'),
    Case('desync', 'sensors', 'right stamps 30 ms behind the left for 10 frames',
         lambda: inj.Desync(0.03, **_w()), message=r'stereo_depth: only \d+ of \d+ stereo pairs synchronized'),
    Case('encoding_16uc1', 'sensors', '10 frames in 16UC1', lambda: inj.Encoding('16UC1', **_w()),
         message=r"visual_odometry: .*unsupported encoding '16UC1'"),
    Case('encoding_bgra8', 'sensors', '10 frames in bgra8', lambda: inj.Encoding('bgra8', **_w()),
         message=r"stereo_depth: .*unsupported encoding 'bgra8'"),
    Case('garbage_image', 'sensors', '10 frames whose data is a third of height x step of noise',
         lambda: inj.Encoding('garbage', **_w()), message=r'visual_odometry: .*data has \d+ bytes, not step x height',
         quick=True),
    Case('size_mismatch', 'sensors', 'the right image at 3/4 size for 10 frames', lambda: inj.Resize(**_w()),
         message=r'stereo_depth: left and right images differ in size'),
    Case('camera_info_zero', 'sensors', 'both camera_info all zero for 10 frames',
         lambda: inj.CameraInfo('zero', **_w()), message=r'visual_odometry: .*camera_info has no valid rectified P'),
    Case('camera_info_nan', 'sensors', 'both camera_info with NaN K, P and size 0 for 10 frames',
         lambda: inj.CameraInfo('nan', **_w()), message=r'stereo_depth: .*camera_info'),
    Case('black', 'sensors', '10 black frames (a tunnel)', lambda: inj.Photometric('black', **_w()),
         message=r'visual_odometry: lost at', recover_s=3.0),
    Case('saturated', 'sensors', '10 saturated frames (glare)', lambda: inj.Photometric('saturated', **_w()),
         message=r'visual_odometry: lost at', recover_s=3.0),
    Case('blurred', 'sensors', '10 frames blurred (Gaussian, sigma 4 px)', lambda: inj.Photometric('blur', **_w()),
         message=r'visual_odometry: lost at', recover_s=3.0),
    Case('cloud_nan', 'sensors', 'a cloud of NaN and Inf points between 10 frames',
         lambda: inj.BadCloud('nan', **_w()), message=r'topview_builder: .* NaN or infinite', quick=True),
    Case('cloud_empty', 'sensors', 'an empty cloud between 10 frames', lambda: inj.BadCloud('empty', **_w()),
         message=r'topview_builder: .* is an empty cloud'),
    # 2. Time
    Case('bag_loop', 'time', 'the bag plays twice: time jumps back 20 s, the car is back at the start; '
         'initialpose is sent again', lambda: inj.Loop(), message=r'pf_localizer: time jumped back by 20\.',
         recover_s=4.0),  # from the re-sent initialpose (5 m, 5 deg), as at any start: 3.3-3.6 s on ci_small
    Case('jump_back', 'time', 'from frame 100 on, every stamp 10 s earlier (a clock set back)',
         lambda: inj.JumpBack(10.0, first=100), message=r'pf_localizer: time jumped back by 9\.9', recover_s=3.0),
    # ... under use_sim_time, with the playback as the /clock (rosbag play --clock)
    Case('clock_pause', 'time', 'use_sim_time: at frame 80 the player pauses 8 s (/clock and frames), then goes on',
         lambda: inj.ClockPause(8.0, frames=True, first=80), use_sim_time=True,
         message=r'stereo_depth: images arrive again .* after 8\.\d s without any'),
    Case('clock_stall', 'time', 'use_sim_time: /clock stands still for frames 60-140 (8 s) while the frames go on',
         lambda: inj.ClockPause(frames=False, first=60, last=140), use_sim_time=True,
         message=r'stereo_depth: /use_sim_time is true but /clock has not advanced', recover_s=3.0, quick=True),
    # 3. Kidnapping: the car jumps 265 m along the road 10 s into demo (satloc.faults.kidnap);
    # pf_localizer must notice and be back under 5 m within 60 s. Lockstep: its global search
    # takes 250-300 ms a frame, too slow for rate 1.
    Case('kidnap', 'kidnapping', 'demo spliced: at 10 s the car jumps to where it is at 40 s (265 m on)',
         lambda: inj.Kidnap(cut_s=10.0, resume_s=40.0), message=r'pf_localizer: lost at', recover_s=60.0,
         error_m=5.0, config='config/faults/kidnap.yaml', rate=None, dataset='demo'),
    # 4. Processes: kill -9 with respawn; each node its own process (nodelets off), and the manager
    *[Case('kill_' + node, 'processes', 'kill -9 %s at frame 60, respawn on' % node,
           (lambda node=node: inj.Kill(node, first=60)), message=r'%s.*(process has died|restarting)' % node,
           kills=node, nodelets=False, respawn=True, recover_s=8.0)
      for node in ('map_server', 'stereo_depth', 'visual_odometry', 'topview_builder', 'cloud_mapper')],
    Case('kill_pf_localizer', 'processes', 'kill -9 pf_localizer at frame 60, respawn and resume on',
         lambda: inj.Kill('pf_localizer', first=60), message=r'pf_localizer: resumed from the pose saved',
         kills='pf_localizer', nodelets=False, respawn=True, recover_s=8.0, quick=True,
         config={'pf_localizer': {'resume': True}}),
    # The manager takes 4 nodelets with it, and all vision is out for 4.6-5.0 s (70 m at 15 m/s,
    # the respawn included): on the demo drive, so that the filter has the time to find its
    # place again. Judged from 8 s, as the single kills are: 3 s after vision is back. From 5 s
    # it would be judged 0.0-0.4 s after, on the cloud that 5 s of dead reckoning spread 10 m
    # along the road, before the satellite factor has chosen among the places the dashed lines
    # repeat at (under 3 m 0.5-2.2 s after vision was back, in the 2 of 3 runs that failed at 5 s).
    Case('kill_nodelet_manager', 'processes',
         'kill -9 the nodelet manager (4 nodelets) at frame 60 of demo, respawn on',
         lambda: inj.Kill('nodelet_manager', first=60), message=r'nodelet_manager.*(process has died|restarting)',
         kills='nodelet_manager', respawn=True, recover_s=8.0, dataset='demo'),
    # 5. Maps: the bundle breaks under the running chain, and map_server/reload is called
    *[Case('map_reload_' + kind, 'maps', 'the bundle breaks at frame 60 (%s), then map_server/reload' % what,
           (lambda kind=kind: inj.MapFault(kind, 'reload', first=60)),
           message=r'map_server: reload failed, keeping the previous map: .*' + pattern, quick=kind == 'truncated')
      for kind, what, pattern in (('missing', 'satellite.png deleted', 'satellite'),
                                  ('truncated', 'satellite.png cut to a third', 'satellite'),
                                  ('corrupt', 'satellite.png overwritten with noise', 'satellite'),
                                  ('bomb', 'satellite.png claims 60000 x 60000 px', 'satellite'),
                                  ('wrong_type', 'map.yaml resolution: a string', 'resolution'))],
    # ... or is broken from the start: map_server refuses it by name, localize names what it waited for
    *[Case('map_start_' + kind, 'maps', 'map_server starts on a bundle whose satellite.png is %s' % what,
           (lambda kind=kind: inj.MapFault(kind, 'start')), message=r'map_server: .*satellite',
           expect_error=r'no map_server layers', kills='map_server', exit_code=1, map_timeout_s=15.0)
      for kind, what in (('missing', 'missing'), ('truncated', 'cut to a third'), ('bomb', 'a decompression bomb'))],
    Case('leave_map', 'maps', 'the map covers only the west 60 % of the drive: the car drives off it',
         lambda: inj.LeaveMap(0.6), message=r'pf_localizer: off the map', error_m=10.0),
    # 6. Faults that hit the estimate (issue 13): judged as the others, with issue 13's bounds
    # (under 5 m within 30 s of the fault's end). ci_small drives 13-17 m/s at 10 Hz.
    # VO either cannot match the false frame (lost) or rejects its step (not one a car makes), at
    # the fault's first frame (the drives start at 1600000000 s, 10 Hz).
    Case('false_step_10m', 'estimate', 'frame 60 carries the images of frame 67: a false VO step of about 10 m '
         '(and one back)', lambda: inj.Foreign(7, first=60, last=61),
         message=r'visual_odometry: (lost at|the step at) 1600000006\.000', recover_s=5.0, error_m=5.0),
    Case('foreign_30', 'estimate', 'demo: frames 100-129 carry the images of frames 400-429, 3 s of another part '
         'of the drive', lambda: inj.Foreign(300, first=100, last=130),
         message=r'visual_odometry: (lost at|the step at) 1600000010\.000', recover_s=30.0, error_m=5.0,
         dataset='demo'),
    Case('satellite_shift_5m', 'estimate', 'the satellite image misregistered by 5 m east against the road map',
         lambda: inj.ShiftedSatellite(5.0), recover_s=0.0, error_m=5.0),
    Case('road_missing', 'estimate', 'the road map lacks the road driven from 30 to 60 % of the drive',
         lambda: inj.RoadMissing(0.3, 0.6), recover_s=0.0, error_m=5.0),
]


def by_name(names):
    known = {c.name: c for c in CASES}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise KeyError('unknown fault(s) %s; known: %s' % (', '.join(unknown), ', '.join(known)))
    return [known[n] for n in names]
