"""small_gicp's figures on the street pair, on this machine, beside `benches/gicp.rs`.

The data README's small_gicp figures were measured elsewhere; this runs the same steps
(`pip install small_gicp==1.0.1`, its Python wheel) with the README's settings so both can be
timed side by side: voxel 0.25 m, k = 20, GICP with max correspondence 2 m, one thread.

    TWINFUSE_SHARED_DATA=/work/shared/data python3 spatial/benches/small_gicp_reference.py
"""

import os
import statistics
import time

import numpy as np
import small_gicp


def read_pcd(path):
    with open(path) as f:
        lines = f.read().split("\n")
    start = next(i for i, line in enumerate(lines) if line.startswith("DATA")) + 1
    rows = [[float(v) for v in line.split()[:3]] for line in lines[start:] if line.strip()]
    return np.array(rows, dtype=np.float64)


def main():
    root = os.environ["TWINFUSE_SHARED_DATA"]
    d = os.path.join(root, "registration", "street_pair_a")
    target = read_pcd(os.path.join(d, "target.pcd"))
    source = read_pcd(os.path.join(d, "source.pcd"))
    gt = np.loadtxt(os.path.join(d, "gt.txt")).reshape(4, 4)
    pre, reg = [], []
    for _ in range(15):
        a = time.process_time()
        t, t_tree = small_gicp.preprocess_points(
            target, downsampling_resolution=0.25, num_neighbors=20, num_threads=1
        )
        s, _ = small_gicp.preprocess_points(
            source, downsampling_resolution=0.25, num_neighbors=20, num_threads=1
        )
        b = time.process_time()
        r = small_gicp.align(
            t, s, t_tree, registration_type="GICP", max_correspondence_distance=2.0,
            num_threads=1,
        )
        c = time.process_time()
        pre.append((b - a) * 1e3)
        reg.append((c - b) * 1e3)
    e = np.linalg.inv(gt) @ r.T_target_source
    print(
        "small_gicp CPU time, median of 15: preprocessing %.1f ms, registration %.1f ms, "
        "%d iterations, %d source points, error %.4f cm"
        % (statistics.median(pre), statistics.median(reg), r.iterations, s.size(),
           np.linalg.norm(e[:3, 3]) * 100)
    )


if __name__ == "__main__":
    main()
