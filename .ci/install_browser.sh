#!/usr/bin/env bash
# Installs Debian's chromium for the browser test (tests/e2e) when it is missing.
# Never fails CI by itself: without chromium the browser tests are skipped, loudly.
if [ -x /usr/bin/chromium ]; then
  exit 0
fi
echo "Installing Debian chromium for the browser tests..."
if command -v apt-get >/dev/null 2>&1 \
   && DEBIAN_FRONTEND=noninteractive apt-get update -qq >/dev/null 2>&1 \
   && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null 2>&1 \
   && [ -x /usr/bin/chromium ]; then
  echo "chromium installed: $(/usr/bin/chromium --version 2>/dev/null)"
else
  echo "WARNING: chromium could not be installed; the browser tests will be SKIPPED" >&2
fi
exit 0
