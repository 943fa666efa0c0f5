import pandas as pd, sys; pd.set_option('display.width',300); pd.set_option('display.max_columns',30)
t=pd.read_csv(sys.argv[1])
t['cond']=t.sensing.str[:2]+'/'+t.noise.astype(str)+'/'+t.mirror_error_pct.astype(int).astype(str)
t=t[t.controller!='traditional']
g=t.groupby(['controller','cond'],sort=False)['reduction_pct'].mean().unstack().round(1)  # mean of x and y
print(g.to_string())
print(t.groupby(['controller','cond'],sort=False)['retained_pct'].mean().unstack().round(0).to_string())
