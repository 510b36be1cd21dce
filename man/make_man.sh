#!/usr/bin/env bash
# Build-time man page from the program's own --help (one source: the CLI11 help text):
#   make_man.sh PROGRAM SECTION "one-line name" INCLUDE.h2m OUT.gz
# help2man renders `PROGRAM --help` and `--version`; INCLUDE adds the sections the help
# cannot hold (exit status, files, examples). For a program with subcommands, each
# subcommand's own --help is appended verbatim as a COMMANDS section, so the man page and
# the CLI can never disagree. Output is gzip -n (no name or time stamp: the package is
# reproducible). Written atomically: a failed run leaves no half-written page.
set -euo pipefail
prog="$1"; section="$2"; name="$3"; include="$4"; out="$5"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT

# roff: a backslash is \e, a line starting with . or ' would be a request: \& before it.
roff_escape() { sed -e 's/\\/\\e/g' -e "s/^\([.']\)/\\\\\&\1/"; }

cp "$include" "$tmp/include.h2m"
# Subcommand names: the indented first words under "Subcommands:" in the top-level help.
subs=$("$prog" --help | awk '/^Subcommands:/{on=1; next} on && /^  [a-z]/{print $1} on && /^[^ ]/{on=0}')
if [ -n "$subs" ]; then
  {
    echo "[COMMANDS]"
    for s in $subs; do
      echo ".SS \"$(basename "$prog") $s\""
      echo ".nf"
      "$prog" "$s" --help | roff_escape
      echo ".fi"
    done
  } >> "$tmp/include.h2m"
fi
help2man --no-info --no-discard-stderr --section="$section" --name="$name" \
  --include="$tmp/include.h2m" --output="$tmp/page" "$prog"
gzip -9n < "$tmp/page" > "$tmp/page.gz"
mv -f "$tmp/page.gz" "$out"
