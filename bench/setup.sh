#!/usr/bin/env bash
# The benchmark environment: .venv-bench with the peers the benchmarks compare against
# (Open3D for alignment, PyMeshLab for cleanup, libigl and trimesh for curvature) and the
# fidmark wheel that scripts/build_wheel.sh built.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv-bench/bin/python ]; then
    python3.11 -m venv .venv-bench
fi
.venv-bench/bin/python -m pip install --quiet "numpy==1.26.4" "open3d==0.20.0"
# PyMeshLab for the cleanup benchmark (bench/cleanup).
.venv-bench/bin/python -m pip install --quiet "pymeshlab==2025.7.post1"
# libigl and trimesh for the curvature stage of the peer suite (bench/suite). trimesh's
# curvature measures need SciPy's k-d tree and Rtree's box index; all pinned to versions
# built for CPython 3.11 with numpy 1.26.
.venv-bench/bin/python -m pip install --quiet "libigl==2.6.3" "trimesh==5.2.5" "scipy==1.15.3" "rtree==1.4.1"
# Open3D's wheel links libusb; Debian ships it as libusb-1.0-0.
if ! .venv-bench/bin/python -c "import open3d" 2>/dev/null; then
    apt-get install -y -q libusb-1.0-0 >/dev/null
fi
wheel=$(ls target/wheels/fidmark-*.whl 2>/dev/null | head -n 1 || true)
if [ -z "$wheel" ]; then
    scripts/build_wheel.sh
    wheel=$(ls target/wheels/fidmark-*.whl | head -n 1)
fi
.venv-bench/bin/python -m pip install --quiet --force-reinstall --no-deps "$wheel"
.venv-bench/bin/python -c "import fidmark, igl, open3d, pymeshlab, rtree, scipy, trimesh"
echo "bench environment ready: .venv-bench"
