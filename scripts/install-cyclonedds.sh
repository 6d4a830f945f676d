#!/usr/bin/env bash
# Creates the Python venv the Tiago bridge's ROS 2 end-to-end tests run their base on
# (Eclipse Cyclone DDS for Python, `cyclonedds` from the Python package index: a wheel
# that carries Cyclone's C library, no ROS 2 needed), only when it is missing or
# incomplete (idempotent). A lock serialises concurrent callers (parallel test
# binaries). Prints nothing when there is nothing to do.
#
# Venv: $BASEPUSH_DDS_VENV, default bridge/.venv-dds (gitignored).
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${BASEPUSH_DDS_VENV:-$PWD/bridge/.venv-dds}"
version=11.0.1
ok() { [ -x "$venv/bin/python" ] && "$venv/bin/python" -c "import cyclonedds.__library__" >/dev/null 2>&1 \
  && [ "$("$venv/bin/python" -c 'import importlib.metadata as m; print(m.version("cyclonedds"))' 2>/dev/null)" = "$version" ]; }
ok && exit 0
mkdir -p "$(dirname "$venv")"
exec 9>/tmp/basepush-install-cyclonedds.lock
flock 9
# Another caller may have installed it while we waited for the lock.
ok && exit 0
python="${PYTHON:-python3}"
# Debian's python3 creates venvs only with python3-venv (ensurepip) installed.
if ! "$python" -c "import ensurepip" >/dev/null 2>&1; then
  ./scripts/install-deps.sh python3-venv >&2
  python=/usr/bin/python3
fi
echo "install-cyclonedds: creating $venv with cyclonedds==$version" >&2
[ -x "$venv/bin/python" ] || "$python" -m venv "$venv"
"$venv/bin/python" -m pip install -q --disable-pip-version-check "cyclonedds==$version" >&2
ok || { echo "install-cyclonedds: cyclonedds does not import from $venv" >&2; exit 1; }
