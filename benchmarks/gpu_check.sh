#!/usr/bin/env bash
# GPU check (issue 6): a fresh venv with jax's CUDA wheels, the devices, then the quick benchmark
# suite (or only its batch part) on the GPU, printing the same table as on the CPU.
#
# Usage (from the repository root, on a machine with an NVIDIA GPU and a CUDA 12 driver):
#     bash benchmarks/gpu_check.sh [--batch-only] [extra benchmarks/run.py arguments]
# Environment: VENV (default .venv-gpu), JAX_CUDA_EXTRA (default cuda12; cuda13 for a CUDA 13
# driver), PYTHON (default python3), OUT (default gpu_results.json).
# About 1–2 min to install (network) and 2–3 min to run --quick. Not yet run: no GPU was available
# when it was written.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv-gpu}
EXTRA=${JAX_CUDA_EXTRA:-cuda12}
PYTHON=${PYTHON:-python3}
OUT=${OUT:-gpu_results.json}
SECTIONS=()
if [[ "${1:-}" == "--batch-only" ]]; then SECTIONS=(--sections batch); shift; fi

if [[ ! -x "$VENV/bin/python" ]]; then
  "$PYTHON" -m venv "$VENV"
  "$VENV/bin/pip" install -q --upgrade pip
  # Same jax as pyproject's pin (0.10.1; 0.10.2 is excluded there), with the CUDA plugin.
  "$VENV/bin/pip" install -q -e . "jax[$EXTRA]==0.10.1"
fi
"$VENV/bin/python" - <<'PY'
import jax
print("jax", jax.__version__, "backend", jax.default_backend())
print("devices:", jax.devices())
if jax.default_backend() != "gpu":
    raise SystemExit("no GPU backend: check the driver and JAX_CUDA_EXTRA")
PY
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv || true
# On a GPU, OpenBLAS threads are irrelevant; XLA's default preallocation (75 %) is fine for one run.
timeout 600 "$VENV/bin/python" benchmarks/run.py --quick --out "$OUT" "${SECTIONS[@]}" "$@"
