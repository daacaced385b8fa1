"""Draw cost right after carves and on settled knowledge (ShrinkingSampling, world 41).

Usage: PYTHONPATH=. python benchmarks/bench_draws_after_carves.py [RULE]   (default obstacle)

A carve of the base tree (a disc of base positions, radius 0.15 m, as the contact rule carves)
before every draw, then before every 8th, 1600 draws each after 3000 warm-up draws: CPU time of
the draw right after a carve and of the others, the tree's ``is_free`` calls and rows the draws
cost (a deterministic proxy: the buffered draws re-check rows after carves), and one draw on the
settled knowledge.
"""
import sys
import time

import numpy as np

from shrink_sampler.carving.base_regions import DiscRegion
from shrink_sampler.carving.knowledge import ShrinkingSampling, ShrinkingSamplingOptions
from shrink_sampler.tree.sample_space_tree import SampleSpaceTree
from shrink_sampler.world import generate_world

calls = {"n": 0, "rows": 0}
original = SampleSpaceTree.is_free
def counted(self, points):
    calls["n"] += 1
    calls["rows"] += len(points)
    return original(self, points)
SampleSpaceTree.is_free = counted

world = generate_world(41)
for every in (1, 8):
    k = ShrinkingSampling(world, ShrinkingSamplingOptions(carve=sys.argv[1] if len(sys.argv) > 1 else "obstacle"),
                          rng=np.random.default_rng(5))
    rng = np.random.default_rng(6)
    centers = rng.uniform(k.low[:2], k.high[:2], size=(4000, 2))
    n_draws = 1600
    for _ in range(3000):
        k.draw()  # warm
    calls.update(n=0, rows=0)
    after, settled = 0.0, 0.0
    n_after = n_settled = 0
    for i in range(n_draws):
        if i % every == 0:
            k.tree.carve_region(DiscRegion(centers[i // every], 0.15, axes=(0, 1)))
            b = time.process_time()
            k.draw()
            after += time.process_time() - b
            n_after += 1
        else:
            b = time.process_time()
            k.draw()
            settled += time.process_time() - b
            n_settled += 1
    c = dict(calls)
    b = time.process_time()
    for _ in range(20000):
        k.draw()
    quiet = (time.process_time() - b) / 20000
    print(f"carve before every {every}. draw: after a carve {1e6*after/n_after:.1f} us ({n_after} draws), "
          f"other draws {1e6*settled/max(n_settled,1):.1f} us; is_free calls {c['n']}, rows {c['rows']}; "
          f"settled knowledge {1e6*quiet:.2f} us/draw; free {k.tree.free_fraction:.3f}")
