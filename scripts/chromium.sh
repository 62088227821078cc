#!/usr/bin/env bash
# Installs Debian's chromium with apt-get when missing and possible (for the `replay --web` browser test);
# never fails `make test`: without it that test is skipped with the reason.
command -v chromium >/dev/null 2>&1 && exit 0
command -v apt-get >/dev/null 2>&1 || { echo "note: no apt-get: the browser test will be skipped" >&2; exit 0; }
SUDO=$([ "$(id -u)" = 0 ] && echo "" || echo sudo)
{ $SUDO apt-get update -qq && $SUDO apt-get install -y -qq chromium; } >/dev/null 2>&1 \
  || echo "note: chromium could not be installed: the browser test will be skipped" >&2
exit 0
