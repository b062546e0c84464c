#!/usr/bin/env bash
# Regenerates requirements/lock.txt: the exact versions of every dependency of the extras that the
# tests, the main job and the documentation use, resolved within pyproject.toml's ranges for this
# Python on Linux x86-64. Run from anywhere: bash requirements/lock.sh
# Installs use it as a constraints file (pip install -c requirements/lock.txt -e ".[EXTRAS]"), so
# an install takes only the extras it names, each at its locked version.
set -euo pipefail
cd "$(dirname "$0")/.."
tools="$(mktemp -d)/venv"
python3 -m venv "$tools"
"$tools/bin/python" -m pip install --quiet "pip==26.3.1" "pip-tools==7.7.0"
# --upgrade: each run takes the newest releases the ranges allow, not the old lock's.
"$tools/bin/pip-compile" --quiet --upgrade --strip-extras --no-emit-index-url \
    --no-emit-find-links --extra dev --extra train --extra fast --extra docs \
    --output-file requirements/lock.txt pyproject.toml
# torch's CPU build is named 2.13.0+cpu where it comes from; "==2.13.0" takes that build where pip
# finds it (the local label ranks above the plain release) and reads the same elsewhere.
sed -i -E 's/^(torch==[0-9.]+)\+cpu$/\1/' requirements/lock.txt
rm -rf "$(dirname "$tools")"
echo "requirements/lock.txt: $(grep -c '==' requirements/lock.txt) pinned packages"
