"""The CPU accounting of localize's timing.json (satloc.node_cpu), against known answers."""
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, os.pardir, os.pardir, 'src'))

from satloc import node_cpu  # noqa: E402


def _spin(seconds):
    end = time.process_time() + seconds
    while time.process_time() < end:
        pass


def test_process_cpu_counts_the_time_of_a_busy_child():
    child = subprocess.Popen([sys.executable, '-c', 'import time\nend = time.process_time() + 0.6\n'
                              'while time.process_time() < end: pass\ntime.sleep(30)'])
    try:
        deadline = time.time() + 20
        used = 0.0
        while time.time() < deadline and used < 0.55:
            time.sleep(0.1)
            used = node_cpu.process_cpu_s(child.pid)
        assert 0.55 <= used < 1.5  # 0.6 s of CPU, in clock ticks (1/100 s)
    finally:
        child.kill()
        child.wait()
    assert node_cpu.process_cpu_s(child.pid) is None  # gone: no figure, no error


def test_summary_gives_milliseconds_per_frame():
    meter = node_cpu.CpuMeter('/satloc')
    meter.processes = {101: ['nodelet_manager'], 102: ['pf_localizer'], 103: ['map_server']}
    meter.start_s = {101: 10.0, 102: 2.0, 103: None}
    meter.self_start = node_cpu.self_cpu_s()
    _spin(0.2)
    meter.self_end = node_cpu.self_cpu_s()
    meter.end_s = {101: 30.0, 102: 3.0, 103: 5.0}
    s = meter.summary(100)
    assert s['frames'] == 100
    assert s['processes']['nodelet_manager'] == {'pid': 101, 'cpu_s': 20.0, 'ms_per_frame': 200.0}
    assert s['processes']['pf_localizer']['ms_per_frame'] == 10.0
    assert 'map_server' not in s['processes']  # no start sample: left out rather than guessed
    own = s['processes']['localize']['cpu_s']
    assert 0.19 <= own < 1.0
    assert abs(s['total_ms_per_frame'] - (210.0 + 10.0 * own)) < 0.2
    assert node_cpu.CpuMeter('/satloc').summary(100) is None  # never started
    assert meter.summary(0) is None
