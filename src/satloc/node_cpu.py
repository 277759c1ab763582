"""CPU time of the chain's processes during a run, for timing.json (issue 10's profile).

The nodes report their own per-frame milliseconds, but on 2 cores what decides real time is
the CPU all processes take per frame, threads included. This reads it from /proc: the
user + system time of every process that hosts a node of the namespace (as nodelets, one
manager hosts several nodes), sampled when playback starts and when it ends, so start-up
(map loading) is left out. CPU seconds depend less than wall times on the machine's load,
but still grow under it (shared caches), so compare runs made at similar loads.
"""
import os
import resource

_TICKS = os.sysconf('SC_CLK_TCK')


def process_cpu_s(pid):
    """User + system CPU seconds of process `pid` (all its threads), or None if it is gone."""
    try:
        with open('/proc/%d/stat' % pid, encoding='ascii') as f:
            text = f.read()
    except OSError:
        return None
    # The command name (field 2) is in parentheses and may hold spaces: split after it.
    fields = text[text.rindex(')') + 2:].split()
    return (int(fields[11]) + int(fields[12])) / float(_TICKS)  # utime, stime: fields 14, 15


def self_cpu_s():
    """CPU seconds of this process (the playback, in localize)."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def chain_processes(namespace, caller_id='/localize_cpu'):
    """{pid: [node names]} of the nodes registered under `namespace` (needs a master)."""
    import rosgraph
    import rosnode
    import xmlrpc.client
    master = rosgraph.Master(caller_id)
    out = {}
    prefix = namespace.rstrip('/') + '/'
    for node in rosnode.get_node_names():
        if not node.startswith(prefix):
            continue
        try:
            uri = rosnode.get_api_uri(master, node, skip_cache=True)
            if not uri:
                continue
            code, _, pid = xmlrpc.client.ServerProxy(uri).getPid(caller_id)
        except (OSError, xmlrpc.client.Error, rosgraph.MasterException, rosnode.ROSNodeIOException):
            continue  # a node that went away meanwhile is left out, not an error
        if code == 1:
            out.setdefault(int(pid), []).append(node[len(prefix):])
    return out


class CpuMeter:
    """Samples the chain's CPU at start() and stop(); summary() gives timing.json's 'cpu'."""

    def __init__(self, namespace):
        self.namespace = namespace
        self.processes = {}
        self.start_s = {}
        self.end_s = {}
        self.self_start = self.self_end = None

    def start(self):
        try:
            self.processes = chain_processes(self.namespace)
        except Exception as e:  # noqa: BLE001 - the figures are optional, the run is not
            print('localize: no CPU figures (cannot list the nodes: %s)' % e)
            self.processes = {}
        self.start_s = {pid: process_cpu_s(pid) for pid in self.processes}
        self.self_start = self_cpu_s()

    def stop(self):
        self.end_s = {pid: process_cpu_s(pid) for pid in self.processes}
        self.self_end = self_cpu_s()

    def summary(self, frames):
        """{'processes': {node names: {pid, cpu_s, ms_per_frame}}, 'total_ms_per_frame',
        'frames'}, or None without samples. 'localize' is the playback (this process)."""
        if self.self_start is None or self.self_end is None or not frames:
            return None
        rows = {}
        for pid, nodes in self.processes.items():
            a, b = self.start_s.get(pid), self.end_s.get(pid)
            if a is None or b is None:
                continue
            # As nodelets, the work is the manager's; each nodelet's loader is a process of its own.
            rows['+'.join(sorted(nodes))] = {'pid': pid, 'cpu_s': round(b - a, 2),
                                             'ms_per_frame': round(1000.0 * (b - a) / frames, 1)}
        used = self.self_end - self.self_start
        rows['localize'] = {'pid': os.getpid(), 'cpu_s': round(used, 2),
                            'ms_per_frame': round(1000.0 * used / frames, 1)}
        total = sum(r['cpu_s'] for r in rows.values())
        return {'processes': rows, 'total_ms_per_frame': round(1000.0 * total / frames, 1), 'frames': frames}
