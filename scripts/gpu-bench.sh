#!/bin/sh
# The issue's GPU floor (issue 10): 1000 shadowed lights at 1920 x 1080, at least 60 frames a second, static scene
# under a changing map. Run on a machine with a GPU and its OpenGL/EGL driver, from a fresh checkout:
#
#     sh scripts/gpu-bench.sh            # writes docs/bench-render-gl-gpu.txt and .json
#
# It makes its own virtual environment (.venv-gpu, Python >= 3.11; PYTHON=... to choose), installs envlights with
# the renderer's extra, prints the GL renderer (and nvidia-smi where there is one) and runs
# `envlights bench render --renderer gl` on that configuration: the 'spheres' scene, lights made from the map's
# upper hemisphere (--gl-upper: every one of the 1000 lights is above the floor and gets a shadow map; the
# "strong (with maps)" column shows it), 128^2 shadow maps, ms a frame by pass (shadow, weak tables, shading),
# plus 1000 strong + 5000 weak and the angular cuts' rows at the same size. The PASS/FAIL line of the floor is
# printed at the end. A software renderer (llvmpipe) is refused: its figures are not the GPU floor's.
set -eu
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
VENV=${VENV:-.venv-gpu}
[ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip
"$VENV/bin/python" -m pip install -q -e ".[gl]"
command -v nvidia-smi >/dev/null 2>&1 && nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv || true
"$VENV/bin/python" - <<'PY'
import sys
from envlights.render.gl import gl_info, is_software
info = gl_info()
print("GL_RENDERER", info["GL_RENDERER"], "|", info["GL_VENDOR"], "|", info["GL_VERSION"])
if is_software():
    sys.exit("gpu-bench: the GL context is a software renderer (" + info["GL_RENDERER"] + "), not a GPU: "
             "install the GPU's EGL driver (e.g. NVIDIA's libEGL_nvidia) or set __EGL_VENDOR_LIBRARY_FILENAMES")
PY
"$VENV/bin/python" -m envlights bench render --renderer gl --gl-parts speed --gl-sizes 1920x1080 \
    --gl-counts 1000:0,1000:5000 --gl-upper --gl-cuts 0,72 --frames 30 \
    --json docs/bench-render-gl-gpu.json | tee docs/bench-render-gl-gpu.txt
