#!/bin/sh
# compose's entrypoint around framed (docker/compose.yaml): `restart: unless-stopped` brings
# a robot back after a crash (exit 1) and after a reboot, but docker's restart policies
# cannot exclude an exit code, and a bad config or input (exit 2) does not fix itself by
# restarting. So exit 2 parks the container: it stays up, says why once in its log, writes no
# results.json (the HEALTHCHECK marks it unhealthy) and is not restarted until the operator
# fixes the config and runs `docker compose up -d` again. Every other exit status is framed's.
# systemd does the same with RestartPreventExitStatus=2.
"$@" &
pid=$!
trap 'kill -TERM "$pid" 2>/dev/null' TERM INT
rc=0
wait "$pid" || rc=$?
# A trapped signal interrupts wait (status > 128): wait again for framed's own status.
while kill -0 "$pid" 2>/dev/null; do
  rc=0
  wait "$pid" || rc=$?
done
if [ "$rc" -eq 2 ]; then
  echo "framed exited 2 (bad config or input, see above): not restarting; fix it and run" \
       "'docker compose up -d' again" >&2
  trap 'exit 0' TERM INT
  while :; do
    sleep 3600 &
    wait $! || true
  done
fi
exit "$rc"
