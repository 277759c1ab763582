"""worlds.png: the sweep at a glance (satloc.worlds.sweep).

Top: per world, the known start's max error and ATE (after the 10 s grace) as bars, green
where it succeeded, red where not (a world that did not run: a red cross), the global start's
max error as a diamond, and the 5 m bound. Bottom: the known max error against six drawn
parameters, to see which of them the failures gather at.
"""
import numpy as np

from satloc.worlds.draw import RANGES

SCATTER_KEYS = ('markings.density', 'satellite.blur_px', 'satellite.misregistration_m',
                'terrain.hill_amplitude_m', 'satellite.resolution_m', 'satellite.appearance_shift')


def _value(w, init, key):
    run = w.get(init) or {}
    v = run.get(key)
    return np.nan if v is None else float(v)


def plot_worlds(doc, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    worlds = doc['worlds']
    fig = plt.figure(figsize=(max(8.0, 0.5 * len(worlds) + 4.0), 8.0))
    top = fig.add_subplot(2, 1, 1)
    x = np.arange(len(worlds))
    ok = [bool((w.get('known') or {}).get('success')) for w in worlds]
    colours = ['tab:green' if s else 'tab:red' for s in ok]
    maxes = [_value(w, 'known', 'max_error_m') for w in worlds]
    top.bar(x - 0.2, maxes, 0.4, color=colours, label='known: max error (from 10 s)')
    top.bar(x + 0.2, [_value(w, 'known', 'ate_rmse_m') for w in worlds], 0.4, color=colours, alpha=0.45,
            label='known: ATE (from 10 s)')
    none = [i for i, m in enumerate(maxes) if np.isnan(m)]
    if none:
        top.plot(none, [0.5] * len(none), 'x', color='tab:red', ms=10, label='no figures')
    g = [(i, _value(w, 'global', 'max_error_m'), bool(w['global']['success'])) for i, w in enumerate(worlds)
         if w.get('global') is not None]
    for i, m, s in g:
        top.plot(i, 0.5 if np.isnan(m) else m, 'D', color='tab:green' if s else 'tab:red', mfc='none', ms=8)
    if g:
        top.plot([], [], 'D', color='k', mfc='none', label='global: max error after convergence')
    top.axhline(5.0, color='k', ls='--', lw=1, label='5 m')
    top.set_yscale('symlog', linthresh=10.0)
    top.set_xticks(x)
    top.set_xticklabels([w['name'].replace('world_', '') for w in worlds])
    top.set_ylabel('m')
    s = doc['summary']
    pct = lambda v: '-' if v is None else '%.0f %%' % v  # noqa: E731
    top.set_title('worlds seed %s: %d of %d; known success %s, global success %s'
                  % (doc['seed'], len(worlds), doc['count'], pct(s['known_success_pct']),
                     pct(s['global_success_pct'])))
    top.legend(fontsize=7, loc='upper right')
    for k, key in enumerate(SCATTER_KEYS):
        ax = fig.add_subplot(2, len(SCATTER_KEYS), len(SCATTER_KEYS) + k + 1)
        xs = [(w.get('params') or {}).get(key) for w in worlds]
        xs = [np.nan if v is None else float(v) for v in xs]
        ax.scatter(xs, [0.0 if np.isnan(m) else m for m in maxes], c=colours, s=18)
        ax.axhline(5.0, color='k', ls='--', lw=0.8)
        ax.set_xlim(*RANGES[key])
        ax.set_yscale('symlog', linthresh=10.0)
        ax.set_xlabel(key.split('.', 1)[1], fontsize=8)
        ax.tick_params(labelsize=7)
        if k == 0:
            ax.set_ylabel('known max error (m)', fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
