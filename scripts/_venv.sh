# Shared by scripts/test and scripts/quickstart: create .venv and install what the caller asks for.
# pip is skipped entirely when pyproject.toml is unchanged since an earlier install that covered every
# requested extra (so a second run is fast). Override the torch requirement with RANTZER_TORCH
# (default: the CPU build torch==2.13.0, installed before the package so no CUDA build is pulled).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${RANTZER_VENV:-$ROOT/.venv}"
PY="${PYTHON:-python3}"

# ensure_venv EXTRAS NEED_TORCH   e.g. ensure_venv "dev,train" yes
ensure_venv() {
  local extras="$1" need_torch="$2"
  if [ ! -x "$VENV/bin/python" ]; then
    "$PY" -m venv "$VENV"
    "$VENV/bin/python" -m pip install -q --upgrade pip
  fi
  local torch_req="${RANTZER_TORCH:-torch==2.13.0}"
  local fingerprint
  fingerprint="$(cat "$ROOT/pyproject.toml"; echo "torch: $torch_req")"
  local stamp
  for stamp in "$VENV"/.rantzer-install-*; do
    [ -f "$stamp" ] || continue
    [ "$(tail -n +2 "$stamp")" = "$fingerprint" ] || continue
    local have missing=no extra
    have=",$(head -n 1 "$stamp"),"
    for extra in ${extras//,/ }; do
      case "$have" in *",$extra,"*) ;; *) missing=yes ;; esac
    done
    if [ "$need_torch" = "yes" ] && [ "${have#*,torch,}" = "$have" ]; then missing=yes; fi
    [ "$missing" = "no" ] && return 0
  done
  local recorded="$extras"
  if [ "$need_torch" = "yes" ]; then
    "$VENV/bin/python" -m pip install -q "$torch_req"
    recorded="$extras,torch"
  fi
  # Hold the installed torch (the CPU build above) while the extras resolve: benchmarl (the marl extra)
  # requires torchvision, and pip would otherwise take its newest release and the newer (CUDA) torch it pins.
  local constraints="$VENV/.rantzer-constraints.txt" torch_version
  if torch_version="$("$VENV/bin/python" -c 'import importlib.metadata as m; print(m.version("torch"))' 2>/dev/null)"; then
    printf 'torch==%s\n' "$torch_version" > "$constraints"
  else
    : > "$constraints"
  fi
  "$VENV/bin/python" -m pip install -q -c "$constraints" -e "$ROOT[$extras]"
  # torchvision from PyPI is built against the CUDA torch and fails to import beside the CPU build (nothing
  # of ours, benchmarl's or torchrl's imports it: torchrl writes mp4 videos with it only). Remove a broken one
  # so that code probing for it finds it absent instead of raising.
  if "$VENV/bin/python" -m pip show -q torchvision > /dev/null 2>&1 \
    && ! "$VENV/bin/python" -c 'import torchvision' > /dev/null 2>&1; then
    "$VENV/bin/python" -m pip uninstall -q -y torchvision
  fi
  printf '%s\n%s' "$recorded" "$fingerprint" > "$VENV/.rantzer-install-$(echo "$recorded" | tr ',' '-')"
}
