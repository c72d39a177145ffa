# shellcheck shell=bash disable=SC2154  # prog, scenario, out, run, ...: set by run_scenario.sh
# vsm_hosts.sh: run_scenario.sh --hosts FILE, one run across several hosts (sourced by
# run_scenario.sh after its options are read; vsm_hosts_run does the whole run and exits).
# docs/multihost.md describes it for users.
#
# FILE: one host a line, `NAME ADDRESS SLOTS EXEC...`: a name (letters, digits, '.', '_', '-'),
# the IPv4 address of the host's interface that faces the others, how many nodes it may run
# (1..118: the participant indices one host holds on a domain, the coordinator, the relay and a
# tool beside them), and the rest of the line the command prefix that runs a program there
# (`ip netns exec vsm-h1`, `ssh -o BatchMode=yes h2`, `srun -N1 -n1 -w h3`; split at blanks,
# no quoting). From '#' to the end of a line is a comment; blank lines are skipped.
#
# The run: the nodes are cut into one contiguous block of the coupling graph per host
# (vsm-coordinator --dds-layout --blocks, core/vsm_place.h), each host's share in proportion
# to its slots; the coordinator (and the relay of a dense run) run on the first host, or
# on --coordinator-host NAME. Every process gets the discovery layout across hosts
# (docs/protocol.md section 9): VSM_DDS_ADDRESS its host's address, VSM_DDS_INDEX its index in a
# free block of its host (vsm-ports --free, run through the host's prefix), VSM_DDS_PEERS only
# the processes it talks to, as ADDR:INDEX on other hosts. Through each host's prefix one
# `vsm-node --spawn` forks that host's nodes (and the relay); the coordinator is started through
# its host's prefix too. All of them get VSM_LAUNCHER_PID=parent: the process the prefix runs
# them under stands in for this script (ip netns exec becomes the program, so that is this
# script; over ssh it is the ssh session on that host, under srun the step daemon), so when the
# launcher or the connection goes, they stop.
# The launcher supervises: a node's exit status is its spawner's STATUS_DIR file, a spawner that
# ends while nodes of its host have none means the host (or its processes) was lost; the run
# then aborts naming the host and its nodes. Files: DIR is read and written by the spawners and
# the coordinator on their hosts, so it must be the same path there (shared with ip netns exec;
# NFS or the like across machines), as must the build and the scenario.

hosts_die() {
  echo "$prog: error: $*" >&2
  exit 2
}

# A word the prefix hands on unchanged: ssh joins its arguments into one line for the remote
# shell, so nothing in them may mean anything to a shell.
hosts_word_ok() { [[ $1 =~ ^[A-Za-z0-9_./:=,@+%-]+$ ]]; }

# hosts_parse FILE: H_NAME, H_ADDR, H_SLOTS, H_EXEC (the prefix, one string), H_LINE (its line)
hosts_parse() {
  local file=$1 raw line lineno=0 name addr slots f=()
  H_NAME=() H_ADDR=() H_SLOTS=() H_EXEC=() H_LINE=()
  [[ -f $file && -r $file ]] || hosts_die "--hosts $file: cannot read the hosts file"
  local -A line_of_name=() line_of_addr=()
  while IFS= read -r raw || [[ -n $raw ]]; do
    lineno=$((lineno + 1))
    line=${raw%%#*}
    read -ra f <<<"$line"
    ((${#f[@]})) || continue
    ((${#f[@]} >= 4)) ||
      hosts_die "$file:$lineno: want NAME ADDRESS SLOTS EXEC... (4 or more fields), got ${#f[@]}: '${line%"${line##*[! ]}"}'"
    name=${f[0]} addr=${f[1]} slots=${f[2]}
    [[ $name =~ ^[A-Za-z0-9][A-Za-z0-9_.-]{0,39}$ ]] ||
      hosts_die "$file:$lineno: host name '$name': letters, digits, '.', '_', '-' (at most 40)"
    [[ -z ${line_of_name[$name]:-} ]] ||
      hosts_die "$file:$lineno: duplicate host name '$name' (already on line ${line_of_name[$name]})"
    if ! [[ $addr =~ ^([0-9]{1,3})\.([0-9]{1,3})\.([0-9]{1,3})\.([0-9]{1,3})$ ]] ||
      ((BASH_REMATCH[1] > 255 || BASH_REMATCH[2] > 255 || BASH_REMATCH[3] > 255 || BASH_REMATCH[4] > 255)); then
      hosts_die "$file:$lineno: address '$addr' of host $name: want the IPv4 address of its interface (e.g. 10.0.0.12)"
    fi
    [[ $addr != 127.* && $addr != 0.* ]] ||
      hosts_die "$file:$lineno: address '$addr' of host $name: a loopback address reaches no other host"
    [[ -z ${line_of_addr[$addr]:-} ]] ||
      hosts_die "$file:$lineno: duplicate address $addr (already on line ${line_of_addr[$addr]}): one line per host"
    if ! [[ $slots =~ ^[0-9]{1,4}$ ]] || ((10#$slots < 1 || 10#$slots > 118)); then
      hosts_die "$file:$lineno: slots '$slots' of host $name: want the number of nodes it may run, 1..118 (a domain's participant indices on one host)"
    fi
    local w
    for w in "${f[@]:3}"; do
      hosts_word_ok "$w" || hosts_die "$file:$lineno: the command prefix of host $name has a word a shell would read differently: '$w'"
    done
    line_of_name[$name]=$lineno line_of_addr[$addr]=$lineno
    H_NAME+=("$name") H_ADDR+=("$addr") H_SLOTS+=($((10#$slots))) H_EXEC+=("${f[*]:3}") H_LINE+=("$lineno")
  done <"$file"
  ((${#H_NAME[@]})) || hosts_die "--hosts $file: names no host (want lines NAME ADDRESS SLOTS EXEC...)"
}

# A range list of node ids: "node-1..node-50, node-77" (ids given in any order).
hosts_ranges() {
  local list="" first="" prev="" id
  for id in $(printf '%s\n' "$@" | sort -n) ""; do
    if [[ -n $id && -n $prev ]] && ((id == prev + 1)); then prev=$id; continue; fi
    if [[ -n $first ]]; then
      list+="${list:+, }node-$first"
      [[ $prev == "$first" ]] || list+="..node-$prev"
    fi
    first=$id prev=$id
  done
  echo "$list"
}

vsm_hosts_run() {
  local hosts_file=$1 chost_name=$2 h k
  [[ -z $secure ]] || hosts_die "--secure does not go with --hosts yet (each host would need its identities)"
  [[ $stagger == 0 ]] || hosts_die "--stagger does not go with --hosts (each host's nodes are forked at once)"
  [[ $SPAWN == fork ]] || hosts_die "--spawn exec does not go with --hosts (one spawner per host forks its nodes)"
  [[ -z ${CYCLONEDDS_URI:-} ]] || hosts_die "--hosts writes each process's DDS configuration itself: unset CYCLONEDDS_URI"
  hosts_parse "$hosts_file"
  local nh=${#H_NAME[@]} ch=0 last_line=${H_LINE[-1]}
  if [[ -n $chost_name ]]; then
    ch=-1
    for ((h = 0; h < nh; h++)); do [[ ${H_NAME[h]} != "$chost_name" ]] || ch=$h; done
    ((ch >= 0)) || hosts_die "--coordinator-host $chost_name: no such host in $hosts_file (${H_NAME[*]})"
  fi
  # every path a remote host is given: absolute (ssh starts in the home directory) and plain
  BUILD_DIR=$(cd "$BUILD_DIR" && pwd)
  scenario=$(cd "$(dirname "$scenario")" && pwd)/$(basename "$scenario")
  [[ -n $out ]] || out=out/$(basename "$scenario" .json)
  [[ $out == /* ]] || out=$PWD/$out # created once the run is accepted
  for ((k = 0; k < ${#coord_flags[@]}; k++)); do
    if [[ ${coord_flags[k]} == --replay ]]; then
      local r=${coord_flags[k + 1]}
      coord_flags[k + 1]=$(cd "$(dirname "$r")" && pwd)/$(basename "$r")
    fi
  done
  local w
  for w in "$BUILD_DIR" "$scenario" "$out" "${coord_flags[@]}"; do
    hosts_word_ok "$w" || hosts_die "with --hosts a path or value goes through each host's command prefix, so it may hold only letters, digits and ._/:=,@+%- (got '$w')"
  done

  # --- layout and placement ---------------------------------------------------------------
  local addr_c=${H_ADDR[ch]} layout n_nodes total=0
  # first the scenario's size (and every check the coordinator makes before a run); an address
  # (with the index the coordinator takes there: a layout is checked whole) lifts the one-host limit
  layout=$(VSM_DDS_ADDRESS=$addr_c VSM_DDS_INDEX=0 "$BUILD_DIR/vsm-coordinator" --dds-layout "$scenario" --domain "$DOMAIN" \
    ${run:+--run "$run"} "${coord_flags[@]}") || exit 2
  n_nodes=$(grep -cv '^relay ' <<<"$layout")
  local sum_text=""
  for ((h = 0; h < nh; h++)); do
    total=$((total + H_SLOTS[h]))
    sum_text+="${sum_text:+ + }${H_NAME[h]} ${H_SLOTS[h]}"
  done
  ((n_nodes <= total)) ||
    hosts_die "$hosts_file:$last_line: too few slots: the $nh hosts hold $total nodes ($sum_text), the scenario $scenario has $n_nodes"
  # shares in proportion to the slots (largest remainders), never above a host's slots
  local share=() rem=() given=0
  for ((h = 0; h < nh; h++)); do
    share[h]=$((n_nodes * H_SLOTS[h] / total)) rem[h]=$((n_nodes * H_SLOTS[h] % total))
    given=$((given + share[h]))
  done
  for h in $(for ((k = 0; k < nh; k++)); do echo "${rem[k]} $k"; done | sort -k1,1nr -k2,2n | awk '{print $2}'); do
    ((given < n_nodes)) || break
    share[h]=$((share[h] + 1)) given=$((given + 1))
  done
  local sizes="" block_host=()
  for ((h = 0; h < nh; h++)); do
    ((share[h] > 0)) || continue
    sizes+="${sizes:+,}${share[h]}" block_host+=("$h")
  done
  layout=$(VSM_DDS_ADDRESS=$addr_c VSM_DDS_INDEX=0 "$BUILD_DIR/vsm-coordinator" --dds-layout "$scenario" --domain "$DOMAIN" \
    ${run:+--run "$run"} --blocks "$sizes" "${coord_flags[@]}") || exit 2
  local -A host_of=() pos_id=() nbs_of=() idx=()
  local ids="" relay_pos="" relay_nbs="" id pos slot nbs
  local -a host_procs=()
  host_procs[ch]="coordinator"
  host_of[coordinator]=$ch
  while read -r id pos slot nbs; do
    [[ -n $id ]] || continue
    if [[ $id == relay ]]; then
      relay_pos=$pos relay_nbs=$nbs host_of[relay]=$ch
      host_procs[ch]+=" relay"
      continue
    fi
    h=${block_host[slot]}
    host_of[$id]=$h pos_id[$pos]=$id nbs_of[$id]=$nbs ids+="${ids:+ }$id"
  done <<<"$layout"
  [[ -z $relay_pos ]] || pos_id[$relay_pos]=relay
  for id in $ids; do host_procs[${host_of[$id]}]+="${host_procs[${host_of[$id]}]:+ }$id"; done

  # --- the output directory (as run_scenario.sh: refused while another run writes into it) --
  if ! mkdir -p "$out/logs" 2>/dev/null || ! [[ -w $out/logs ]]; then
    hosts_die "cannot create the output directory $out/logs (--out $out)"
  fi
  local out_fd
  exec {out_fd}<>"$out/.vsm-run.lock" || hosts_die "cannot open $out/.vsm-run.lock (--out $out)"
  if command -v flock >/dev/null && ! flock -n "$out_fd"; then
    hosts_die "--out $out: the directory is in use by another run ($(tr '\n' ' ' <"$out/.vsm-run.lock")); its files are left alone"
  fi
  note=$out/logs/run_scenario.signal
  rm -f "$out/trajectory.csv" "$out/coi.csv" "$out/summary.json" "$out/events.csv" "$out/power_sharing.txt" \
    "$out"/logs/*.log "$note" "$out"/logs/.spawned-* "$out"/logs/.spawn-*
  rm -rf "$out"/logs/.status-*
  local drawn=0
  if [[ -z $run ]]; then
    printf -v run '%08x' "${SRANDOM:-$(od -An -N4 -tu4 /dev/urandom)}"
    [[ $run != 00000000 ]] || run=1
    drawn=1
  fi
  local detach=()
  if command -v setsid >/dev/null && [[ $- != *m* ]]; then detach=(setsid); fi
  # the settings every process takes from the environment: passed on explicitly, since a
  # remote host's process does not inherit this one's environment
  local pass=() v
  for v in VSM_TIMEOUT_SCALE VSM_DDS_HEARTBEAT_MS VSM_DDS_TRACE VSM_EXCHANGE VSM_NODE_DRIVE VSM_NODE_STALL_AT; do
    if [[ -n ${!v:-} ]]; then
      hosts_word_ok "${!v}" || hosts_die "$v='${!v}' cannot go through a host's command prefix"
      pass+=("$v=${!v}")
    fi
  done

  # --- participant indices: a free block on each host, asked through its prefix ------------
  local pre=() hbase=() p
  local -a count=() qpid=()
  for ((h = 0; h < nh; h++)); do
    read -ra p <<<"${host_procs[h]:-}"
    count[h]=${#p[@]}
    ((count[h])) || continue
    read -ra pre <<<"${H_EXEC[h]}"
    "${pre[@]}" "$BUILD_DIR/vsm-ports" --domain "$DOMAIN" --free "${count[h]}" </dev/null \
      >"$out/logs/.ports-${H_NAME[h]}" 2>&1 &
    qpid[h]=$!
  done
  for ((h = 0; h < nh; h++)); do
    ((count[h])) || continue
    if ! wait "${qpid[h]}" || ! read -r "hbase[h]" <"$out/logs/.ports-${H_NAME[h]}" || ! [[ ${hbase[h]} =~ ^[0-9]+$ ]]; then
      echo "$prog: error: host ${H_NAME[h]} (${H_ADDR[h]}, line ${H_LINE[h]}): no block of ${count[h]} free participant indices on domain $DOMAIN, or its command prefix '${H_EXEC[h]}' failed: $(head -c 300 "$out/logs/.ports-${H_NAME[h]}" | tr '\n' ' ')" >&2
      exit 1
    fi
    read -ra p <<<"${host_procs[h]}"
    for ((k = 0; k < ${#p[@]}; k++)); do idx[${p[k]}]=$((hbase[h] + k)); done
  done
  rm -f "$out"/logs/.ports-*
  # peer ADDR:INDEX of process $2 as seen from process $1 (a plain index on the same host)
  local peers
  hosts_peer() {
    local hp=${host_of[$2]}
    if [[ $hp == "${host_of[$1]}" ]]; then peers+="${peers:+,}${idx[$2]}"; else peers+="${peers:+,}${H_ADDR[hp]}:${idx[$2]}"; fi
  }
  # env of process $1: lenv=(...)
  local lenv=()
  hosts_env() {
    local q=$1 hq=${host_of[$1]} pp
    peers=""
    if [[ $q == coordinator ]]; then
      peers='*' # every index here (tools too), and every other host with processes of the run
      for ((k = 0; k < nh; k++)); do ((k == hq || count[k] == 0)) || peers+=",${H_ADDR[k]}"; done
    else
      hosts_peer "$q" coordinator
      if [[ $q == relay ]]; then
        for pp in ${relay_nbs//,/ }; do hosts_peer "$q" "${pos_id[$pp]}"; done
      else
        for pp in ${nbs_of[$q]//,/ }; do hosts_peer "$q" "${pos_id[$pp]}"; done
      fi
    fi
    lenv=("VSM_DDS_ADDRESS=${H_ADDR[hq]}" "VSM_DDS_INDEX=${idx[$q]}" "VSM_DDS_PEERS=$peers" "${pass[@]}")
  }

  # --- supervision state, cleanup and signals -----------------------------------------------
  local -A left=() # local PIDs (the prefix processes: the coordinator, the spawners)
  local -A nstat=() npid=() # node -> its status ("" while running), node -> its PID on its host
  local -a sp=() sdir=()
  coord_pid=""
  # shellcheck disable=SC2317  # invoked through the EXIT trap
  hosts_cleanup() {
    # the spawners stop their nodes (TERM forwarded, KILL after 2 s); a node whose spawner had
    # to be killed gets SIGTERM from the kernel (PR_SET_PDEATHSIG). Over ssh or srun the end of
    # the local ssh or srun ends the remote session, and with it (VSM_LAUNCHER_PID=parent) the
    # spawner and the coordinator there.
    vsm_stop_pids 4 "${!left[@]}"
    wait 2>/dev/null || true
  }
  trap hosts_cleanup EXIT
  # shellcheck disable=SC2034  # read by run_scenario.sh's die_by_signal (on_signal)
  cleanup_fn=hosts_cleanup
  trap 'on_signal INT' INT
  trap 'on_signal TERM' TERM
  trap 'on_signal HUP' HUP

  # --- starting -------------------------------------------------------------------------------
  VSM_LAUNCH_TIME=${EPOCHREALTIME:-$(date +%s.%N)}
  VSM_LAUNCH_TIME=${VSM_LAUNCH_TIME/[!0-9]/.}
  # the coordinator takes the directory's lock itself on its host (a descriptor does not cross
  # ssh): ours is let go just before it starts
  hosts_start_coordinator() {
    read -ra pre <<<"${H_EXEC[ch]}"
    hosts_env coordinator
    exec {out_fd}>&-
    "${detach[@]}" "${pre[@]}" env "${lenv[@]}" VSM_RUN_DRAWN=$drawn VSM_LAUNCHER_PID=parent \
      VSM_LAUNCH_TIME="$VSM_LAUNCH_TIME" "$BUILD_DIR/vsm-coordinator" "$scenario" --out "$out" --run "$run" \
      --domain "$DOMAIN" --signal-note "$note" "${coord_flags[@]}" "${progress[@]}" \
      3>&2 </dev/null >"$out/power_sharing.txt" 2>"$out/logs/coordinator.log" &
    coord_pid=$!
    left[$coord_pid]=1
  }
  hosts_start_spawners() {
    local q line e
    for ((h = 0; h < nh; h++)); do
      local spec=$out/logs/.spawn-${H_NAME[h]} n_here=0
      sdir[h]=$out/logs/.status-${H_NAME[h]}
      for q in ${host_procs[h]:-}; do
        [[ $q != coordinator ]] || continue
        hosts_env "$q"
        if [[ $q == relay ]]; then line="relay"$'\t-\t'"$out/logs/relay.log"; else line="$q"$'\t-\t'"$out/logs/node-$q.log"; fi
        for e in "${lenv[@]}"; do line+=$'\t'"$e"; done
        printf '%s\n' "$line"
        n_here=$((n_here + 1))
      done >"$spec"
      if ((n_here == 0)); then rm -f "$spec"; continue; fi
      mkdir -p "${sdir[h]}"
      read -ra pre <<<"${H_EXEC[h]}"
      "${detach[@]}" "${pre[@]}" env VSM_LAUNCHER_PID=parent "$BUILD_DIR/vsm-node" --spawn "$spec" "${sdir[h]}" \
        --run "$run" --domain "$DOMAIN" ${start_timeout:+--start-timeout "$start_timeout"} \
        </dev/null >"$out/logs/.spawned-${H_NAME[h]}" 2>"$out/logs/spawner-${H_NAME[h]}.log" &
      sp[h]=$!
      left[${sp[h]}]=1
    done
  }
  if ((nodes_first)); then
    hosts_start_spawners
    hosts_start_coordinator
  else
    hosts_start_coordinator
    hosts_start_spawners
  fi
  # each spawner says "ID PID" for every process it forked
  local t_end=$((SECONDS + 10 + n_nodes / 10)) status=0 fail_deadline="" spawned=() line
  for ((h = 0; h < nh; h++)); do
    [[ -n ${sp[h]:-} ]] || continue
    local want=0
    for q in ${host_procs[h]}; do [[ $q == coordinator ]] || want=$((want + 1)); done
    while :; do
      spawned=()
      [[ ! -f $out/logs/.spawned-${H_NAME[h]} ]] || mapfile -t spawned <"$out/logs/.spawned-${H_NAME[h]}"
      ((${#spawned[@]} < want)) || break
      if ! kill -0 "${sp[h]}" 2>/dev/null || ((SECONDS >= t_end)); then
        echo "$prog: error: host ${H_NAME[h]} (${H_ADDR[h]}): its spawner (pid ${sp[h]}, through '${H_EXEC[h]}') started ${#spawned[@]} of $want processes; see $out/logs/spawner-${H_NAME[h]}.log" >&2
        status=1 fail_deadline=$SECONDS
        break
      fi
      vsm_nap 0.01
    done
    for line in "${spawned[@]}"; do
      id=${line%% *}
      npid[$id]=${line#* } nstat[$id]=""
    done
  done
  { # NAME PID lines, as on one host (a spawner is spawner-HOST; remote PIDs are the host's)
    [[ -z ${coord_pid:-} ]] || echo "coordinator $coord_pid"
    for id in $(printf '%s\n' "${!npid[@]}" | sort -n); do
      if [[ $id == relay ]]; then echo "relay ${npid[$id]}"; else echo "node-$id ${npid[$id]}"; fi
    done
    for ((h = 0; h < nh; h++)); do [[ -z ${sp[h]:-} ]] || echo "spawner-${H_NAME[h]} ${sp[h]}"; done
  } >"$out/pids"
  echo "$prog: run $run on $nh hosts: $(for ((h = 0; h < nh; h++)); do
    printf '%s%s %s' "$( ((h)) && echo '; ')" "${H_NAME[h]}" "$(wc -w <<<"${host_procs[h]:-}" | tr -d ' ') processes"
  done)" >"$out/logs/run_scenario.hosts"
  for ((h = 0; h < nh; h++)); do
    printf '%s %s %s\n' "${H_NAME[h]}" "${H_ADDR[h]}" "${host_procs[h]:-}"
  done >>"$out/logs/run_scenario.hosts"

  # --- supervising ----------------------------------------------------------------------------
  local -A host_lost=() fail_by=() # host -> why; "host rc" -> node ids
  local n_left=${#npid[@]} rc q
  while ((${#left[@]} || n_left)); do
    for q in "${!nstat[@]}"; do
      [[ -z ${nstat[$q]} ]] || continue
      h=${host_of[$q]}
      if [[ -f ${sdir[h]}/${npid[$q]} ]]; then
        read -r rc 2>/dev/null <"${sdir[h]}/${npid[$q]}" || rc=1
        nstat[$q]=$rc n_left=$((n_left - 1))
        if ((rc != 0)); then
          fail_by["$h $rc"]+=" $q"
          ((status)) || fail_deadline=$((SECONDS + GRACE))
          status=1
        fi
      elif [[ -n ${host_lost[$h]:-} ]]; then
        nstat[$q]=lost n_left=$((n_left - 1))
        fail_by["$h lost"]+=" $q"
      fi
    done
    for p in "${!left[@]}"; do
      kill -0 "$p" 2>/dev/null && continue
      rc=0
      wait "$p" 2>/dev/null || rc=$?
      unset "left[$p]"
      if [[ $p == "$coord_pid" ]]; then
        if ((rc != 0)); then
          echo "$prog: error: coordinator (pid $p, host ${H_NAME[ch]}) exited with status $rc; last lines of $out/logs/coordinator.log:" >&2
          tail -n 3 "$out/logs/coordinator.log" | sed 's/^/  /' >&2
          ((status)) || fail_deadline=$((SECONDS + GRACE))
          status=1
          ((rc != 2)) || status=2 fail_deadline=$SECONDS
        fi
        continue
      fi
      for ((h = 0; h < nh; h++)); do [[ ${sp[h]:-} != "$p" ]] || break; done
      # a spawner ends after its last node; statuses it wrote are there now. Give a shared
      # file system a moment, then whatever has none was lost with the host.
      local missing=() t_w
      for ((t_w = 0; t_w < 50; t_w++)); do
        missing=()
        for q in ${host_procs[h]}; do
          [[ $q == coordinator || -z ${npid[$q]:-} || -n ${nstat[$q]} || -f ${sdir[h]}/${npid[$q]} ]] || missing+=("$q")
        done
        ((${#missing[@]})) || break
        vsm_nap 0.02
      done
      if ((rc != 0 || ${#missing[@]})); then
        local how="exited with status $rc"
        ((rc <= 128)) || how="was killed by SIG$(kill -l $((rc - 128)) 2>/dev/null || echo $((rc - 128)))"
        host_lost[$h]="its spawner (pid $p, through '${H_EXEC[h]}') $how"
        if ((${#missing[@]})); then
          local nm=()
          for q in "${missing[@]}"; do [[ $q == relay ]] || nm+=("$q"); done
          echo "$prog: error: host ${H_NAME[h]} (${H_ADDR[h]}) lost: ${host_lost[$h]}; ${#missing[@]} of its processes ended without a status: $(hosts_ranges "${nm[@]}")$( [[ " ${missing[*]} " != *" relay "* ]] || echo ', relay')" >&2
        else
          echo "$prog: error: host ${H_NAME[h]} (${H_ADDR[h]}): ${host_lost[$h]}; see $out/logs/spawner-${H_NAME[h]}.log" >&2
        fi
        ((status)) || fail_deadline=$((SECONDS + GRACE))
        status=1
      fi
    done
    ((${#left[@]} || n_left)) || break
    if [[ -n $fail_deadline ]] && ((SECONDS >= fail_deadline)); then
      ((status == 2)) || echo "$prog: error: processes still running ${GRACE}s after a failure; stopping them on every host" >&2
      break
    fi
    vsm_nap 0.05
  done
  for k in "${!fail_by[@]}"; do
    read -r h rc <<<"$k"
    local ns=() relay_too=""
    for q in ${fail_by[$k]}; do if [[ $q == relay ]]; then relay_too=", relay"; else ns+=("$q"); fi; done
    [[ $rc != lost ]] || continue # said above, with the host
    echo "$prog: error: host ${H_NAME[h]}: $(hosts_ranges "${ns[@]}")$relay_too ($(wc -w <<<"${fail_by[$k]}" | tr -d ' ') processes) exited with status $rc: see $out/logs/" >&2
  done
  ((${#left[@]} == 0 && n_left == 0 || status != 0)) || status=1
  if ((status == 0)); then
    ((quiet)) || cat "$out/power_sharing.txt"
    echo "$prog: run $run ok on $nh hosts: outputs in $out" >&2
  else
    echo "$prog: run $run failed: see $out/logs/" >&2
    [[ -z $first_sig ]] || ((status != 1)) || die_by_signal "$first_sig"
  fi
  exit "$status"
}
