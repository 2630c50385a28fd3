import sys, numpy as np, mitsuba as mi
mi.set_variant('scalar_rgb')
def load(p): return np.array(mi.Bitmap(p), dtype=np.float64)[..., :3]
ref = load('/work/main/scenes/caustic/reference.exr')
H, W, _ = ref.shape
def blocks(a): return a.reshape(H//8, 8, W//8, 8, 3).mean(axis=(1, 3))
rb = blocks(ref); mean = ref.mean()
pmax = ref.max(axis=2).reshape(H//8,8,W//8,8).max(axis=(1,3))
print("image mean", mean, "ref max", ref.max())
for p in sys.argv[1:]:
    img = load(p).reshape(H, 2, W, 2, 3).mean(axis=(1, 3))
    b = blocks(img); d = ((b - rb)**2).mean(axis=2)
    idx = np.argsort(d.ravel())[::-1][:6]
    tot = d.sum()
    print(p, ' '.join(f"({i//32},{i%32}) share {d.ravel()[i]/tot:.2f} ref {rb.reshape(-1,3)[i].mean():.3f} img {b.reshape(-1,3)[i].mean():.3f} refmaxpix {pmax.ravel()[i]:.1f}" for i in idx))
