#!/usr/bin/env bash
# Installs everything devvfs needs, idempotently, into the project folder (git-ignored):
#   - Debian packages the build needs (cmake for the bundled Box2D), when missing; as root also
#     slurm-wlm and munge (the Slurm launcher's live test);
#   - .venv: the Python reference (Gymnasium 1.4.0, box2d 2.3.10, mujoco 3.17.0) for the
#     fidelity tests and the comparison benchmarks;
#   - .venv: kubernetes-validate (scripts/requirements-deploy.txt), which checks the Kubernetes
#     manifests offline (orchestrator/tests/k8s.rs);
#   - .deps/mujoco/lib: MuJoCo 3.17.0's shared library, taken from PyPI's mujoco==3.17.0 wheel,
#     which .cargo/config.toml points mujoco-rs at;
#   - .deps/gymnasium-assets: Gymnasium's MuJoCo model files (humanoid.xml), compiled into the
#     actor crate so its binaries need nothing at run time but libmujoco.
# Safe to run again: each step is skipped when its result is already in place.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
say() { printf '[setup] %s\n' "$*" >&2; }

# --- Debian packages --------------------------------------------------------------------------
need_apt=()
command -v cmake >/dev/null 2>&1 || need_apt+=(cmake)
command -v c++ >/dev/null 2>&1 || need_apt+=(g++)
command -v python3 >/dev/null 2>&1 || need_apt+=(python3 python3-venv)
# iproute2 (`ip`) for tests/tests/multi_host.rs, which runs only as root (network namespaces).
if [ "$(id -u)" -eq 0 ]; then command -v ip >/dev/null 2>&1 || [ -x /usr/sbin/ip ] || [ -x /sbin/ip ] || need_apt+=(iproute2); fi
if ((${#need_apt[@]})); then
  if [ "$(id -u)" -ne 0 ] && ! command -v sudo >/dev/null 2>&1; then
    say "missing Debian packages: ${need_apt[*]}; install them (apt-get install ${need_apt[*]}) and rerun"
    exit 1
  fi
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO=sudo
  say "installing Debian packages: ${need_apt[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need_apt[@]}" >/dev/null
fi

# --- Slurm (orchestrator/tests/slurm_live.rs starts a one-node cluster of its own) ---------------
# Debian's slurm-wlm (slurmctld, slurmd, sbatch, ...) and munge, as root only: the live test
# runs its daemons as root and skips itself without them.
if [ "$(id -u)" -eq 0 ]; then
  need_slurm=()
  [ -x /usr/sbin/slurmctld ] && [ -x /usr/sbin/slurmd ] && command -v sbatch >/dev/null 2>&1 || need_slurm+=(slurm-wlm)
  [ -x /usr/sbin/munged ] || need_slurm+=(munge)
  if ((${#need_slurm[@]})); then
    say "installing Debian packages for the Slurm live test: ${need_slurm[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need_slurm[@]}" >/dev/null
  fi
else
  say "not root: skipping slurm-wlm and munge (orchestrator/tests/slurm_live.rs then skips itself)"
fi

# --- Python reference environment -------------------------------------------------------------
requirements="$root/scripts/requirements-reference.txt"
venv="$root/.venv"
stamp="$venv/.devvfs-requirements"
if [ ! -x "$venv/bin/python" ] || ! cmp -s "$requirements" "$stamp"; then
  if [ ! -x "$venv/bin/python" ]; then
    say "creating $venv"
    if ! python3 -m venv "$venv" 2>/dev/null; then
      SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO=sudo
      $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq python3-venv >/dev/null
      rm -rf "$venv"; python3 -m venv "$venv"
    fi
  fi
  say "installing the Python reference packages (scripts/requirements-reference.txt)"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check -r "$requirements"
  cp "$requirements" "$stamp"
fi

# --- Deployment tooling: kubernetes-validate (offline Kubernetes schemas) into .venv ------------
deploy_req="$root/scripts/requirements-deploy.txt"
deploy_stamp="$venv/.devvfs-requirements-deploy"
if [ ! -x "$venv/bin/kubernetes-validate" ] || ! cmp -s "$deploy_req" "$deploy_stamp"; then
  say "installing the deployment tooling (scripts/requirements-deploy.txt)"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check -r "$deploy_req"
  cp "$deploy_req" "$deploy_stamp"
fi

# --- MuJoCo shared library from the mujoco==3.17.0 wheel --------------------------------------
mj_dir="$root/.deps/mujoco/lib"
if [ ! -e "$mj_dir/libmujoco.so.3.17.0" ]; then
  say "installing MuJoCo 3.17.0's shared library into $mj_dir"
  src="$("$venv/bin/python" -c 'import mujoco, os; print(os.path.dirname(mujoco.__file__))')"
  mkdir -p "$mj_dir"
  cp "$src/libmujoco.so.3.17.0" "$mj_dir/"
fi
ln -sfn libmujoco.so.3.17.0 "$mj_dir/libmujoco.so"

# --- Gymnasium's own MuJoCo model files (never hand-copied: taken from the installed package) --
assets="$root/.deps/gymnasium-assets"
if [ ! -e "$assets/humanoid.xml" ] || ! cmp -s "$requirements" "$assets/.devvfs-requirements"; then
  say "copying Gymnasium's MuJoCo assets into $assets"
  src="$("$venv/bin/python" -c 'import gymnasium, os; print(os.path.join(os.path.dirname(gymnasium.__file__), "envs", "mujoco", "assets"))')"
  mkdir -p "$assets"
  cp "$src"/*.xml "$assets/"
  cp "$requirements" "$assets/.devvfs-requirements"
fi
say "ready"
