# Shared by scripts/test and scripts/quickstart: create .venv and install what the caller asks for,
# skipping pip entirely when pyproject.toml and the requested extras are unchanged since the last run.
# Override the torch requirement with RANTZER_TORCH (default: the CPU build torch==2.13.0).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${RANTZER_VENV:-$ROOT/.venv}"
PY="${PYTHON:-python3}"
ensure_venv() {
  local extras="$1" need_torch="$2"
  if [ ! -x "$VENV/bin/python" ]; then
    "$PY" -m venv "$VENV"
    "$VENV/bin/python" -m pip install -q --upgrade pip
  fi
  local torch_req="${RANTZER_TORCH:-torch==2.13.0}"
  local stamp="$VENV/.rantzer-install-$(echo "$extras" | tr ',' '-')"
  local want
  want="$(cat "$ROOT/pyproject.toml"; echo "$extras $need_torch $torch_req")"
  if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    return 0
  fi
  if [ "$need_torch" = "yes" ]; then
    "$VENV/bin/python" -m pip install -q "$torch_req"
  fi
  "$VENV/bin/python" -m pip install -q -e "$ROOT[$extras]"
  printf '%s' "$want" > "$stamp"
}
