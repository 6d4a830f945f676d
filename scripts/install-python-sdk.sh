#!/usr/bin/env bash
# Makes the Python venv of the perception SDK's tests, idempotently: a venv (Debian's
# /usr/bin/python3, python3-venv) with iceoryx2 0.10.0 from the Python package index and
# the repository's own package (python/, `pip install ./python`), reinstalled only when
# its sources changed. Prints the venv's python on stdout. A lock serialises callers.
#
#   scripts/install-python-sdk.sh [VENV_DIR]     (default: target/perception-venv)
set -euo pipefail
cd "$(dirname "$0")/.."
venv=${1:-target/perception-venv}
iox_version=0.10.0
py=/usr/bin/python3

sources_hash() {
  find python -type f \( -name '*.py' -o -name '*.toml' \) -not -path '*/build/*' -print0 \
    | sort -z | xargs -0 sha256sum | sha256sum | cut -d' ' -f1
}

ready() {
  [ -x "$venv/bin/python" ] \
    && "$venv/bin/python" -c "import importlib.metadata as m, sys; sys.exit(m.version('iceoryx2') != '$iox_version')" 2>/dev/null \
    && [ "$(cat "$venv/.basepush-sources" 2>/dev/null)" = "$(sources_hash)" ]
}

if ready; then echo "$venv/bin/python"; exit 0; fi

if ! "$py" -c 'import venv, ensurepip' 2>/dev/null; then
  ./scripts/install-deps.sh python3-venv >&2
fi
mkdir -p "$(dirname "$venv")"
exec 9>/tmp/basepush-install-python-sdk.lock
flock 9
# Another caller may have finished while we waited for the lock.
if ready; then echo "$venv/bin/python"; exit 0; fi
echo "install-python-sdk: preparing $venv" >&2
[ -x "$venv/bin/python" ] || "$py" -m venv "$venv" >&2
"$venv/bin/python" -m pip install -q --disable-pip-version-check "iceoryx2==$iox_version" >&2
"$venv/bin/python" -m pip install -q --disable-pip-version-check --no-deps --force-reinstall ./python >&2
rm -rf python/build python/*.egg-info
sources_hash > "$venv/.basepush-sources"
echo "$venv/bin/python"
