import sys, numpy as np, mitsuba as mi
mi.set_variant('scalar_rgb')
def load(p): return np.array(mi.Bitmap(p), dtype=np.float64)[..., :3]
ref = load('/work/main/scenes/caustic/reference.exr')
var = load('/work/main/scenes/caustic/reference.variance.exr')
H, W, _ = ref.shape
def blocks(a):
    return a.reshape(H//8, 8, W//8, 8, 3).mean(axis=(1, 3))
rb = blocks(ref); vb = blocks(var) / 64.0
mean = ref.mean()
for p in sys.argv[1:]:
    img = load(p)
    img = img.reshape(H, 2, W, 2, 3).mean(axis=(1, 3))
    d = blocks(img) - rb
    mse = (d**2).mean(); noise = vb.mean()
    e = np.sqrt(max(mse - noise, 0)) / mean
    # share of the squared error in the top 1% / 5% blocks
    per = (d**2).mean(axis=2).ravel(); per.sort()
    top = per[::-1]
    n = len(top)
    print(f"{p}: block error {e:.5f}; top 1% of blocks {top[:n//100].sum()/per.sum():.2f} of the squared error, top 5% {top[:n//20].sum()/per.sum():.2f}")
