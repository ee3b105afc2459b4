#!/usr/bin/env bash
# One-shot, idempotent set-up for a fresh Debian 12/13 machine (run as root, or with sudo available):
#   1. system packages: a lavapipe (Mesa >= 24.3) that SAPIEN can render with on the CPU;
#   2. a virtual environment in .venv at the repo root with the project and its test extras;
#   3. optionally the main job or the tests:
#        bash scripts/setup.sh demo   # then render the shipped policy's demo episode to outputs/demo.mp4
#                                     # (... demo --policy oracle: the privileged oracle instead)
#        bash scripts/setup.sh all    # demo, then a short CPU training run and its evaluation
#        bash scripts/setup.sh test   # then run the test suite
# Re-running it on a machine that already has everything takes a few seconds.
set -euo pipefail
cd "$(dirname "$0")/.."

SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi

mesa_ok() {
  # SAPIEN 3 needs VK_KHR_external_semaphore_fd, which lavapipe has from Mesa 24.3 on.
  local v
  v=$(dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null || true)
  [[ -n "$v" ]] && dpkg --compare-versions "$v" ge 24.3 && dpkg-query -W libvulkan1 >/dev/null 2>&1
}

if ! mesa_ok; then
  . /etc/os-release
  echo "[setup] installing a recent lavapipe (Mesa >= 24.3) for ${PRETTY_NAME}"
  if [[ "${VERSION_CODENAME:-}" == "bookworm" ]]; then
    # Debian 12 ships Mesa 22.3, too old; its backports suite has Mesa 25.
    $SUDO tee /etc/apt/sources.list.d/bookworm-backports.sources >/dev/null <<'SRC'
Types: deb
URIs: http://deb.debian.org/debian
Suites: bookworm-backports
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
SRC
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq -t bookworm-backports mesa-vulkan-drivers libvulkan1
  else
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq mesa-vulkan-drivers libvulkan1
  fi
  mesa_ok || { echo "[setup] ERROR: mesa-vulkan-drivers >= 24.3 could not be installed" >&2; exit 1; }
fi

PY=${PYTHON:-python3}
if ! "$PY" -c "import venv, ensurepip" >/dev/null 2>&1; then
  echo "[setup] installing python3-venv"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq python3-venv python3-dev
fi
stamp=.venv/.rearrange-setup-stamp
want=$(cat pyproject.toml requirements.lock scripts/setup.sh | sha256sum | cut -d' ' -f1)
if [[ -f $stamp && "$(cat $stamp)" == "$want" ]]; then
  echo "[setup] .venv is up to date"
else
  [[ -x .venv/bin/python ]] || "$PY" -m venv .venv
  .venv/bin/python -m pip install -q --upgrade pip
  lock_python=$(sed -n '1s/.*Python \([0-9.]*\),.*/\1/p' requirements.lock)
  venv_python=$(.venv/bin/python -c 'import sys; print(sys.version.split()[0])')
  if [[ "$lock_python" == "$venv_python" ]]; then
    # the exact versions the project is tested with, then the project itself
    .venv/bin/python -m pip install -q --no-deps -r requirements.lock
    .venv/bin/python -m pip install -q --no-deps -e ".[test,ray]"
  else
    echo "[setup] Python $venv_python is not the Python $lock_python of requirements.lock: installing from pyproject.toml's bounds"
    # torch 2.14.1 / torchvision 0.29.1 are the pair that resolves together with torchrl 0.15.
    .venv/bin/python -m pip install -q "torch==2.14.1" "torchvision==0.29.1"
    .venv/bin/python -m pip install -q -e ".[test,ray]"
  fi
  # sapien pulls in opencv-python (GUI build) next to our opencv-python-headless; both own cv2/.
  # Keep only the headless build so that cv2 imports without X11/GL libraries.
  if .venv/bin/python -m pip show -q opencv-python >/dev/null 2>&1; then
    .venv/bin/python -m pip uninstall -q -y opencv-python
    .venv/bin/python -m pip install -q --force-reinstall --no-deps opencv-python-headless
  fi
  echo "$want" > $stamp
fi
echo "[setup] done: $(.venv/bin/python -c 'import torch, torchrl, mani_skill, sapien; print("torch", torch.__version__, "torchrl", torchrl.__version__, "mani_skill", mani_skill.__version__, "sapien", sapien.__version__)')"

export WANDB_MODE=${WANDB_MODE:-offline}
# the demo: the shipped policy (pretrained/, the CPU recipe trained once) on a novel-shape scene;
# one seed, so its caption quotes the policy's protocol result from the card
demo=(.venv/bin/rearrange demo --policy shipped --scenario general --num-objects 4 --shapes test --seed 1
  --out outputs/demo.mp4)
case "${1:-}" in
  "") ;;
  demo) shift; exec "${demo[@]}" "$@" ;;
  test) shift; exec .venv/bin/python -m pytest -q -p no:cacheprovider "$@" ;;
  all)
    shift
    "${demo[@]}"
    if [[ -f runs/quickstart/config.json ]]; then
      .venv/bin/rearrange train --resume runs/quickstart
    else
      .venv/bin/rearrange train --config experiments/cpu.yaml --run-dir runs/quickstart iterations=100 "$@"
    fi
    exec .venv/bin/rearrange eval --checkpoint runs/quickstart --protocol paper --episodes 1 --with-oracle \
      --out-dir outputs/quickstart_eval ;;
  *) echo "usage: bash scripts/setup.sh [demo|all|test] [extra arguments]" >&2; exit 2 ;;
esac
