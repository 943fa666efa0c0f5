import pandas as pd, glob
df = pd.concat([pd.read_csv(f) for f in sorted(glob.glob('/tmp/adapt_exp/final_*.csv'))])
pid = df[df.controller == 'traditional'].set_index(['variant', 'segment'])[['gain_x', 'gain_y']]
for (v, line), g in df.groupby(['variant', 'line']):
    t = g.groupby('controller')[['gain_x', 'gain_y']].mean().round(3)
    print(f"\n{v}  {'line minutes' if line else 'ordinary minutes'} (segments {sorted(g.segment.unique())}): mean RMS gain x / y")
    for c in ['traditional', 'feedforward', 'feedforward_adaptive', 'feedforward_adaptive_rls', 'linear', 'linear_adaptive', 'supervised_static', 'supervised']:
        if c in t.index:
            s = f"  {c:26s} {t.loc[c, 'gain_x']:.3f} / {t.loc[c, 'gain_y']:.3f}"
            gg = g[g.controller == c]
            if 'recovery_ms' in gg and gg.recovery_ms.notna().any():
                s += f"   recovery {gg.recovery_ms.min():.0f}-{gg.recovery_ms.max():.0f} ms   after-onset(+1s) gain {gg.after_gain_x.mean():.3f} / {gg.after_gain_y.mean():.3f}"
            s += f"   cpu {gg.cpu_s.mean():.2f} s"
            print(s)
m = df.merge(pid.rename(columns={'gain_x': 'px', 'gain_y': 'py'}), left_on=['variant', 'segment'], right_index=True)
m['worse'] = (m.gain_x > m.px) | (m.gain_y > m.py)
print('\nminutes worse than the PID on segment RMS (either axis) / minutes:')
print({c: f"{int(w)}/{n}" for c, w, n in zip(m.groupby('controller').worse.sum().index, m.groupby('controller').worse.sum(), m.groupby('controller').size())})
