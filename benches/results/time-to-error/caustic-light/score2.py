import sys, numpy as np, mitsuba as mi
mi.set_variant('scalar_rgb')
def load(p): return np.array(mi.Bitmap(p), dtype=np.float64)[..., :3]
ref = load('/work/main/scenes/caustic/reference.exr'); var = load('/work/main/scenes/caustic/reference.variance.exr')
H, W, _ = ref.shape
hot = ref.max(axis=2) > 20
k = hot.copy()
for dy in (-1,0,1):
    for dx in (-1,0,1):
        k |= np.roll(np.roll(hot, dy, 0), dx, 1)
keep = ~k
print("left out", k.sum())
def bm(a, w):
    s = (a*w[...,None]).reshape(H//8,8,W//8,8,3).sum(axis=(1,3)); n = w.reshape(H//8,8,W//8,8).sum(axis=(1,3))
    return s, n
w = keep.astype(float)
rs, n = bm(ref, w); vs, _ = bm(var, w)
ok = n > 0
mean = (ref*w[...,None]).sum()/w.sum()/3
for p in sys.argv[1:]:
    img = load(p).reshape(H, 2, W, 2, 3).mean(axis=(1, 3))
    s, _ = bm(img, w)
    d = (s[ok] - rs[ok]) / n[ok][:,None]
    noise = (vs[ok] / n[ok][:,None]**2).mean()
    e = np.sqrt(max((d**2).mean() - noise, 0)) / mean
    per = (d**2).mean(axis=1); per = np.sort(per)[::-1]
    print(f"{p}: block error without the light {e:.5f}; top 1% {per[:len(per)//100].sum()/per.sum():.2f}")
