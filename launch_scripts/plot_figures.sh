#!/usr/bin/env bash
# plot_figures.sh -- draw the paper's figures (Figs 1A/1B/2A/2B plus a
# natural-vs-PI comparison) from vsmsync run directories, using gnuplot.
#
# Each run directory holds trajectory.csv (long format, header
# t,node,theta,omega,theta_rel,z,u,p_m,p_e; one row per node per sample) and,
# optionally, summary.json (only used for titles and the disturbance marker).
set -euo pipefail

readonly PROG="plot_figures.sh"
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
json="${VSM_BUILD_DIR:-$(dirname "$here")/build}/vsm-json"

usage() {
    cat <<'EOF'
Usage:
  plot_figures.sh --natural DIR_A --pi DIR_B --out FIGDIR [--disturbance-time T]
  plot_figures.sh --run DIR [--out FIGDIR] [--disturbance-time T]
  plot_figures.sh --help

Paired mode (--natural/--pi) writes into FIGDIR:
  fig1a_natural_omega.png      frequency deviation omega vs t, natural run (Fig 1A)
  fig1b_natural_theta_rel.png  relative angle theta_rel vs t, natural run (Fig 1B)
  fig2a_pi_omega.png           omega vs t, PI run (Fig 2A)
  fig2b_pi_theta_rel.png       theta_rel vs t, PI run (Fig 2B)
  fig3_compare_omega.png       natural (solid) vs PI (dashed), same colour per node
  fig3_compare_theta_rel.png   likewise for theta_rel

Single-run mode (--run) writes omega.png and theta_rel.png into FIGDIR
(default: DIR itself).

Each run DIR must contain trajectory.csv with the columns
t,node,theta,omega,theta_rel,z,u,p_m,p_e (one row per node per sample; node is
an integer id). Nodes are discovered from the CSV; they are labelled "Osc. k"
with k = id+1 when ids start at 0, otherwise k = id.

The disturbance time is marked with a dotted vertical line when it is given
with --disturbance-time, or found in DIR/summary.json (t_first_disturbance, read
with vsm-json from $VSM_BUILD_DIR, default the repository's build/).

Exit status: 0 every PNG written and non-empty; 1 failure; 2 usage error.
EOF
}

die_usage() {
    printf '%s: error: %s (see --help)\n' "$PROG" "$1" >&2
    exit 2
}

die() {
    printf '%s: error: %s\n' "$PROG" "$1" >&2
    exit 1
}

# clean TEXT: whitespace runs as one space, no leading or trailing space, at most 60 characters
clean() {
    local words=()
    read -r -a words <<<"$1" || true
    local s="${words[*]}"
    printf '%s' "${s:0:60}"
}

# ---------------------------------------------------------------- arguments
natural_dir=""
pi_dir=""
run_dir=""
out_dir=""
t_dist_override=""
have_natural=0
have_pi=0
have_run=0
have_out=0

need_value() {
    # $1 flag, $2 number of remaining args (including the flag), $3 the value
    if [[ "$2" -lt 2 || -z "$3" || "$3" == --* ]]; then
        die_usage "option $1 requires a value"
    fi
}

while [[ $# -gt 0 ]]; do
    arg="$1"
    val=""
    has_inline=0
    if [[ "$arg" == --*=* ]]; then
        val="${arg#*=}"
        arg="${arg%%=*}"
        has_inline=1
    fi
    case "$arg" in
        -h | --help)
            usage
            exit 0
            ;;
        --natural | --pi | --run | --out | --disturbance-time)
            if [[ "$has_inline" -eq 1 ]]; then
                [[ -n "$val" ]] || die_usage "option $arg requires a value"
                shift 1
            else
                need_value "$arg" "$#" "${2-}"
                val="$2"
                shift 2
            fi
            case "$arg" in
                --natural) natural_dir="$val"; have_natural=1 ;;
                --pi) pi_dir="$val"; have_pi=1 ;;
                --run) run_dir="$val"; have_run=1 ;;
                --out) out_dir="$val"; have_out=1 ;;
                --disturbance-time) t_dist_override="$val" ;;
            esac
            ;;
        *)
            die_usage "unknown argument '$1'"
            ;;
    esac
done

if [[ "$have_run" -eq 1 ]]; then
    if [[ "$have_natural" -eq 1 || "$have_pi" -eq 1 ]]; then
        die_usage "--run cannot be combined with --natural/--pi"
    fi
    mode="single"
    [[ "$have_out" -eq 1 ]] || out_dir="$run_dir"
elif [[ "$have_natural" -eq 1 || "$have_pi" -eq 1 ]]; then
    [[ "$have_natural" -eq 1 ]] || die_usage "--pi given without --natural"
    [[ "$have_pi" -eq 1 ]] || die_usage "--natural given without --pi"
    [[ "$have_out" -eq 1 ]] || die_usage "--out FIGDIR is required with --natural/--pi"
    mode="pair"
else
    die_usage "nothing to do: give --natural DIR --pi DIR --out FIGDIR, or --run DIR"
fi

if [[ -n "$t_dist_override" ]] &&
    ! [[ "$t_dist_override" =~ ^[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?$ ]]; then
    die_usage "--disturbance-time expects a number, got '$t_dist_override'"
fi

# ------------------------------------------------------------ prerequisites
command -v gnuplot >/dev/null 2>&1 || die "gnuplot is not installed (apt-get install gnuplot-nox)"

check_run_dir() {
    [[ -d "$1" ]] || die "run directory '$1' does not exist"
    [[ -f "$1/trajectory.csv" ]] || die "missing $1/trajectory.csv"
    [[ -r "$1/trajectory.csv" ]] || die "cannot read $1/trajectory.csv"
}
if [[ "$mode" == "single" ]]; then
    check_run_dir "$run_dir"
else
    check_run_dir "$natural_dir"
    check_run_dir "$pi_dir"
fi

mkdir -p -- "$out_dir" 2>/dev/null || die "cannot create output directory '$out_dir'"
[[ -w "$out_dir" ]] || die "output directory '$out_dir' is not writable"

tmp="$(mktemp -d "${TMPDIR:-/tmp}/plot_figures.XXXXXX")" || die "mktemp failed"
cleanup() { rm -rf -- "$tmp"; }
trap cleanup EXIT
trap 'exit 1' INT TERM HUP

if gnuplot -e 'set terminal' 2>&1 | grep -w pngcairo >/dev/null; then
    terminal='set terminal pngcairo size 900,560 enhanced font "DejaVu Sans,11"'
else
    terminal='set terminal png size 900,560 enhanced'
fi

# Colour per node (cycled; ten, so that the 39-bus case's machines all differ), colour-blind-friendly first.
colours=("#0072B2" "#D55E00" "#009E73" "#CC79A7" "#E69F00" "#56B4E9" "#000000" "#8C564B" "#B2182B" "#7570B3")

# Quote a string as a gnuplot single-quoted literal ('' escapes ').
gq() {
    local s="${1//\'/\'\'}"
    printf "'%s'" "$s"
}

# ------------------------------------------------------------ data handling
# split_run TAG DIR: writes $tmp/TAG.ids (sorted node ids) and, per node,
# $tmp/TAG.node.ID with whitespace-separated columns "t omega theta_rel".
split_run() {
    local tag="$1" dir="$2" csv="$2/trajectory.csv"
    if ! awk -F',' -v out="$tmp/$tag" -v csv="$csv" '
        function fail(msg) { print msg > "/dev/stderr"; bad = 1; exit 1 }
        { sub(/\r$/, "") }
        NR == 1 {
            if (substr($0, 1, 3) == "\357\273\277") $0 = substr($0, 4)
            for (i = 1; i <= NF; i++) { h = $i; gsub(/^[ \t"]+|[ \t"]+$/, "", h); col[h] = i }
            if (!("t" in col) || !("node" in col) || !("omega" in col) || !("theta_rel" in col))
                fail(csv ": header must contain t,node,omega,theta_rel (got \"" $0 "\")")
            ct = col["t"]; cn = col["node"]; co = col["omega"]; cr = col["theta_rel"]
            need = ct; if (cn > need) need = cn; if (co > need) need = co; if (cr > need) need = cr
            next
        }
        /^[ \t]*$/ { next }
        {
            if (NF < need) fail(csv ":" NR ": expected at least " need " fields, got " NF)
            id = $cn; gsub(/[ \t"]/, "", id)
            if (id !~ /^-?[0-9]+$/) fail(csv ":" NR ": node id \"" id "\" is not an integer")
            id = id + 0
            if (!(id in seen)) { seen[id] = 1; ids[++n] = id }
            print $ct, $co, $cr > (out ".node." id)
            rows++
        }
        END {
            if (bad) exit 1
            if (rows == 0) { print csv ": no data rows" > "/dev/stderr"; exit 1 }
            for (k = 1; k <= n; k++) print ids[k] > (out ".ids.unsorted")
        }
    ' "$csv" 2>"$tmp/$tag.err"; then
        die "$(head -n 1 "$tmp/$tag.err" 2>/dev/null || echo "cannot parse $csv")"
    fi
    sort -n -u "$tmp/$tag.ids.unsorted" >"$tmp/$tag.ids"

    # Optional metadata from summary.json (read with vsm-json): scenario, controller,
    # disturbance time (as Python's repr writes it: 3.0), whitespace collapsed, 60 characters.
    local scen="" ctrl="" tdist="" meta=()
    if [[ -f "$dir/summary.json" && -x "$json" ]] &&
        mapfile -t meta < <("$json" --shortest --default "" "$dir/summary.json" scenario controller \
            t_first_disturbance 2>/dev/null) && ((${#meta[@]} == 3)); then
        scen="$(clean "${meta[0]}")"
        ctrl="$(clean "${meta[1]}")"
        [[ "${meta[2]}" == null ]] || tdist="$(clean "${meta[2]}")"
    fi
    [[ -z "$t_dist_override" ]] || tdist="$t_dist_override"
    printf '%s\n' "$scen" >"$tmp/$tag.scenario"
    printf '%s\n' "$ctrl" >"$tmp/$tag.controller"
    printf '%s\n' "$tdist" >"$tmp/$tag.tdist"
}

# Label base: 1 when the smallest id (over all runs plotted) is 0, else 0.
label_offset=0
compute_offset() {
    local min
    min="$(sort -n "$@" | sed -n 1p)" # sed reads it all: no SIGPIPE under pipefail
    if [[ "$min" == "0" ]]; then label_offset=1; else label_offset=0; fi
}
osc_label() { printf 'Osc. %d' "$(($1 + label_offset))"; }

# Subtitle from summary.json (scenario / controller), may be empty.
describe() {
    local tag="$1" scen ctrl s=""
    scen="$(cat "$tmp/$tag.scenario")"
    ctrl="$(cat "$tmp/$tag.controller")"
    [[ -z "$scen" ]] || s="scenario: $scen"
    if [[ -n "$ctrl" ]]; then
        [[ -z "$s" ]] || s="$s, "
        s="${s}controller: $ctrl"
    fi
    printf '%s' "$s"
}

# ------------------------------------------------------------ gnuplot
# Common preamble: terminal, output, labels, title, disturbance marker.
# gp_preamble OUTFILE YLABEL TITLE SUBTITLE TDIST
gp_preamble() {
    local outfile="$1" ylabel="$2" title="$3" sub="$4" tdist="$5"
    printf '%s\n' "set encoding utf8" "$terminal"
    printf 'set output %s\n' "$(gq "$outfile")"
    printf 'set xlabel %s\n' "$(gq "Time t (s)")"
    printf 'set ylabel %s\n' "$(gq "$ylabel")"
    if [[ -n "$sub" ]]; then
        # noenhanced: scenario names may contain '_' or '^'.
        printf 'set title %s."\\n".%s noenhanced\n' "$(gq "$title")" "$(gq "($sub)")"
    else
        printf 'set title %s noenhanced\n' "$(gq "$title")"
    fi
    cat <<'GP'
set grid xtics ytics lc rgb "#c4c4c4" lw 1 dt 3
set key outside right top vertical Left reverse samplen 2.5 spacing 1.2
set border 3 lw 1.2
set tics nomirror out
set autoscale xfixmin
set autoscale xfixmax
set offsets 0, 0, graph 0.06, graph 0.06
set xzeroaxis lt 1 lc rgb "#909090" lw 1
GP
    if [[ -n "$tdist" ]]; then
        printf 'set arrow 1 from first %s, graph 0 to first %s, graph 1 nohead dt 3 lw 1.5 lc rgb "#606060" back\n' "$tdist" "$tdist"
        printf 'set label 1 %s at first %s, graph 0.97 offset 0.6,0 left tc rgb "#606060" font ",9"\n' \
            "$(gq "disturbance t = ${tdist} s")" "$tdist"
    fi
}

# Column in the per-node files: 2 = omega, 3 = theta_rel.
# plot_single TAG COLUMN YLABEL TITLE OUTFILE
plot_single() {
    local tag="$1" column="$2" ylabel="$3" title="$4" outfile="$5"
    local script="${outfile%.png}.gp" id idx=0 sep="plot "
    {
        gp_preamble "$outfile" "$ylabel" "$title" "$(describe "$tag")" "$(cat "$tmp/$tag.tdist")"
        while read -r id; do
            printf '%s%s using 1:%d with lines lw 2 lc rgb "%s" dt 1 title %s' \
                "$sep" "$(gq "$tmp/$tag.node.$id")" "$column" \
                "${colours[idx % ${#colours[@]}]}" "$(gq "$(osc_label "$id")")"
            sep=", \\"$'\n'"     "
            idx=$((idx + 1))
        done <"$tmp/$tag.ids"
        printf '\n'
    } >"$script"
    run_gnuplot "$script" "$outfile"
}

# plot_compare COLUMN YLABEL TITLE OUTFILE   (uses tags "nat" and "pi")
plot_compare() {
    local column="$1" ylabel="$2" title="$3" outfile="$4"
    local script="${outfile%.png}.gp" id idx=0 sep="plot " colour tdist
    tdist="$(cat "$tmp/nat.tdist")"
    [[ -n "$tdist" ]] || tdist="$(cat "$tmp/pi.tdist")"
    {
        gp_preamble "$outfile" "$ylabel" "$title" "" "$tdist"
        while read -r id; do
            colour="${colours[idx % ${#colours[@]}]}"
            if [[ -f "$tmp/nat.node.$id" ]]; then
                printf '%s%s using 1:%d with lines lw 2 lc rgb "%s" dt 1 title %s' \
                    "$sep" "$(gq "$tmp/nat.node.$id")" "$column" "$colour" \
                    "$(gq "$(osc_label "$id") natural")"
                sep=", \\"$'\n'"     "
            fi
            if [[ -f "$tmp/pi.node.$id" ]]; then
                printf '%s%s using 1:%d with lines lw 2 lc rgb "%s" dt (14,7) title %s' \
                    "$sep" "$(gq "$tmp/pi.node.$id")" "$column" "$colour" \
                    "$(gq "$(osc_label "$id") PI")"
                sep=", \\"$'\n'"     "
            fi
            idx=$((idx + 1))
        done < <(sort -n -u "$tmp/nat.ids" "$tmp/pi.ids")
        printf '\n'
    } >"$script"
    run_gnuplot "$script" "$outfile"
}

# Render into the temp dir; the caller moves finished PNGs into place.
run_gnuplot() {
    local script="$1" outfile="$2"
    if ! gnuplot "$script" >"$script.log" 2>&1; then
        die "gnuplot failed for $(basename "$outfile"): $(grep -v '^[[:space:]]*$' "$script.log" | tail -n 1)"
    fi
    [[ -s "$outfile" ]] || die "gnuplot produced an empty $(basename "$outfile")"
}

publish() {
    local name
    for name in "$@"; do
        [[ -s "$tmp/png/$name" ]] || die "$name was not produced"
        mv -f -- "$tmp/png/$name" "$out_dir/$name" || die "cannot write $out_dir/$name"
        [[ -s "$out_dir/$name" ]] || die "$out_dir/$name is empty"
    done
}

mkdir -p "$tmp/png"
ylab_omega="Frequency deviation ω (rad/s)"
ylab_theta="Relative angle θ_{rel} (rad)"

if [[ "$mode" == "single" ]]; then
    split_run run "$run_dir"
    compute_offset "$tmp/run.ids"
    name="$(basename -- "$(cd -- "$run_dir" && pwd)")"
    plot_single run 2 "$ylab_omega" "Frequency deviation vs time — $name" "$tmp/png/omega.png"
    plot_single run 3 "$ylab_theta" "Relative phase angle vs time — $name" "$tmp/png/theta_rel.png"
    publish omega.png theta_rel.png
    printf '%s: wrote %s/{omega,theta_rel}.png\n' "$PROG" "$out_dir"
else
    split_run nat "$natural_dir"
    split_run pi "$pi_dir"
    compute_offset "$tmp/nat.ids" "$tmp/pi.ids"
    plot_single nat 2 "$ylab_omega" "Fig. 1A — Frequency deviations, natural response (no reference)" \
        "$tmp/png/fig1a_natural_omega.png"
    plot_single nat 3 "$ylab_theta" "Fig. 1B — Relative phase angles, natural response (no reference)" \
        "$tmp/png/fig1b_natural_theta_rel.png"
    plot_single pi 2 "$ylab_omega" "Fig. 2A — Frequency deviations, PI reference tracking" \
        "$tmp/png/fig2a_pi_omega.png"
    plot_single pi 3 "$ylab_theta" "Fig. 2B — Relative phase angles, PI reference tracking" \
        "$tmp/png/fig2b_pi_theta_rel.png"
    plot_compare 2 "$ylab_omega" "Frequency deviations — natural (solid) vs PI (dashed)" \
        "$tmp/png/fig3_compare_omega.png"
    plot_compare 3 "$ylab_theta" "Relative phase angles — natural (solid) vs PI (dashed)" \
        "$tmp/png/fig3_compare_theta_rel.png"
    publish fig1a_natural_omega.png fig1b_natural_theta_rel.png fig2a_pi_omega.png \
        fig2b_pi_theta_rel.png fig3_compare_omega.png fig3_compare_theta_rel.png
    printf '%s: wrote 6 figures to %s\n' "$PROG" "$out_dir"
fi
