#!/usr/bin/env bash
# make_credentials.sh: DDS Security credentials for a vsmsync run, made with openssl.
#
#   launch_scripts/make_credentials.sh DIR --scenario SCENARIO.json [options]
#
# Creates in DIR a CA (identity CA and permissions CA in one), one identity (EC P-256 key and
# certificate signed by the CA) per scenario node and for the coordinator, the relay of a dense run, the injector
# (vsm-inject) and the monitor (vsm-monitor), the governance document and one permissions
# document per identity, both signed by the CA (S/MIME, as Cyclone DDS reads them), and per
# identity a Cyclone DDS config: the loopback settings of launch_scripts/cyclonedds-loopback.xml
# plus a <Security> section with that identity. Use it with
#   launch_scripts/run_scenario.sh SCENARIO.json --secure DIR
#   CYCLONEDDS_URI=file://DIR/injector/cyclonedds.xml build/vsm-inject ...
# See docs/security.md. Exit status: 0 ok, 1 openssl failed, 2 usage error.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(dirname "$here")
BUILD_DIR=${VSM_BUILD_DIR:-$repo/build}
LOOPBACK_XML=$here/cyclonedds-loopback.xml
PLUGIN_DIR=${VSM_DDS_SECURITY_DIR:-/usr/lib/x86_64-linux-gnu/libddsc0debian}
prog=make_credentials.sh

usage() {
  cat <<EOF
usage: $prog DIR --scenario SCENARIO.json [options]
Create DDS Security credentials for SCENARIO's run in DIR (created if missing).
  --scenario FILE   the scenario whose node ids get identities (vsm-coordinator --check)
  --days N          validity of certificates and permissions in days (default 365)
  --org NAME        organisation in every subject name, no spaces or commas (default vsmsync)
  --build DIR       where vsm-coordinator is (default \$VSM_BUILD_DIR or repo/build; now $BUILD_DIR)
  --force           replace existing credentials in DIR (the CA too)
  -h, --help        this text
Layout: DIR/ca/{ca.pem,ca.key}, DIR/governance.{xml,p7s}, and for each identity NAME in
coordinator, relay, injector, monitor, node-<id>: DIR/NAME/{key.pem,cert.pem,permissions.xml,
permissions.p7s,cyclonedds.xml}. Keep DIR/ca/ca.key private: whoever has it can mint identities.
Security plugins are taken from \$VSM_DDS_SECURITY_DIR (now $PLUGIN_DIR).
Exit status: 0 ok, 1 openssl failed, 2 usage error.
EOF
}

die_usage() {
  echo "$prog: error: $*" >&2
  echo "$prog: see --help" >&2
  exit 2
}
need_value() { [[ $# -ge 2 && -n $2 && $2 != --* ]] || die_usage "option $1 needs a value"; }

dir="" scenario="" days=365 org=vsmsync force=0
while [[ $# -gt 0 ]]; do
  case $1 in
    --scenario) need_value "$@"; scenario=$2; shift 2 ;;
    --days) need_value "$@"; days=$2; shift 2 ;;
    --org) need_value "$@"; org=$2; shift 2 ;;
    --build) need_value "$@"; BUILD_DIR=$2; shift 2 ;;
    --force) force=1; shift ;;
    -h | --help) usage; exit 0 ;;
    -*) die_usage "unknown option $1" ;;
    *)
      [[ -z $dir ]] || die_usage "only one DIR may be given (got '$dir' and '$1')"
      dir=$1; shift ;;
  esac
done
[[ -n $dir ]] || die_usage "missing DIR"
[[ -n $scenario ]] || die_usage "missing --scenario SCENARIO.json"
[[ $days =~ ^[1-9][0-9]{0,4}$ ]] || die_usage "--days must be a whole number in [1, 99999] (got '$days')"
[[ $org =~ ^[A-Za-z0-9._-]+$ ]] || die_usage "--org must be letters, digits, '.', '_' or '-' (got '$org')"
command -v openssl >/dev/null || { echo "$prog: error: openssl not found (apt-get install openssl)" >&2; exit 2; }
[[ -x $BUILD_DIR/vsm-coordinator ]] || { echo "$prog: error: $BUILD_DIR/vsm-coordinator not found: build first" >&2; exit 2; }
[[ -r $scenario ]] || { echo "$prog: error: $scenario: cannot read scenario file" >&2; exit 2; }
[[ -r $LOOPBACK_XML ]] || { echo "$prog: error: $LOOPBACK_XML not found" >&2; exit 2; }
[[ $(grep -c '</Domain>' "$LOOPBACK_XML") == 1 ]] || { echo "$prog: error: $LOOPBACK_XML: expected one </Domain>" >&2; exit 2; }
for lib in auth ac crypto; do
  [[ -r $PLUGIN_DIR/libdds_security_$lib.so ]] ||
    { echo "$prog: error: $PLUGIN_DIR/libdds_security_$lib.so not found (set VSM_DDS_SECURITY_DIR)" >&2; exit 2; }
done
ids=$("$BUILD_DIR/vsm-coordinator" --check "$scenario") || exit 2
if [[ -e $dir/ca/ca.pem ]] && ((!force)); then
  echo "$prog: error: $dir already holds credentials (use --force to replace them)" >&2
  exit 2
fi
mkdir -p "$dir/ca"
dir=$(cd "$dir" && pwd) # the Cyclone configs need absolute file: URIs
umask 077

ossl() { # openssl with its chatter kept for the error message only
  local err
  if ! err=$(openssl "$@" 2>&1 >/dev/null); then
    echo "$prog: error: openssl $1 failed: $err" >&2
    exit 1
  fi
}

# Subject name as Cyclone DDS compares it: the certificate's, printed in RFC 2253 form
# (most specific first, no spaces after the commas).
subject_of() { openssl x509 -in "$1" -noout -subject -nameopt RFC2253 | sed 's/^subject=//'; }

# --- the CA: identity CA and permissions CA ---------------------------------------------------
ca=$dir/ca
ossl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$ca/ca.key"
ossl req -x509 -new -key "$ca/ca.key" -sha256 -days "$days" -subj "/O=$org/CN=$org-ca" \
  -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,digitalSignature,keyCertSign,cRLSign" \
  -out "$ca/ca.pem"

sign() { # sign DOC.xml into DOC.p7s (S/MIME, text mode, signed by the CA)
  ossl smime -sign -text -in "$1" -out "${1%.xml}.p7s" -signer "$ca/ca.pem" -inkey "$ca/ca.key"
}

not_before=$(date -u -d '-1 hour' +%Y-%m-%dT%H:%M:%S)
not_after=$(date -u -d "+$days days" +%Y-%m-%dT%H:%M:%S)

# --- governance: the domain's rules ------------------------------------------------------------
# Only authenticated participants with permissions may join; discovery and liveliness traffic is
# encrypted; every vsm_* topic requires read and write permission, its data is encrypted and its
# submessages (DATA, HEARTBEAT, ACKNACK) are signed. Topics not matching vsm_* cannot be created.
cat >"$dir/governance.xml" <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<!-- vsmsync governance (made by make_credentials.sh): see docs/security.md -->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>0</min><max>230</max></id_range></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>vsm_*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>SIGN</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
EOF
sign "$dir/governance.xml"

# --- permissions: what each identity may publish and subscribe ---------------------------------
# Every vsmsync process creates all ten vsm_* topics, and Cyclone lets a participant create a
# topic only if some criterion of its grant names it; the last criterion (no partitions) names
# them all but allows no reader or writer in any partition.
crit() { # crit publish|subscribe PARTITION TOPIC...
  local kind=$1 part=$2 t
  shift 2
  printf '        <%s>\n          <topics>' "$kind"
  for t in "$@"; do printf '<topic>%s</topic>' "$t"; done
  printf '</topics>\n          <partitions><partition>%s</partition></partitions>\n        </%s>\n' "$part" "$kind"
}
rules_for() { # the allow rule's criteria for an identity
  case $1 in
    coordinator)
      crit publish vsm vsm_config vsm_run vsm_reply vsm_network
      crit subscribe vsm vsm_join vsm_request vsm_run
      crit publish 'vsm.run.*' vsm_tick vsm_status vsm_trace
      crit subscribe 'vsm.run.*' vsm_report ;;
    node-*)
      crit publish vsm vsm_join
      crit subscribe vsm vsm_config vsm_network
      crit publish 'vsm.run.*' vsm_state vsm_stage vsm_report
      crit subscribe 'vsm.run.*' vsm_tick vsm_state vsm_stage vsm_bundle ;;
    relay) # a dense run's relay (vsm-relay): every node's State and Stage in, bundles out
      crit publish vsm vsm_join
      crit subscribe vsm vsm_config vsm_network
      crit publish 'vsm.run.*' vsm_bundle
      crit subscribe 'vsm.run.*' vsm_tick vsm_state vsm_stage ;;
    injector)
      crit publish vsm vsm_request
      crit subscribe vsm vsm_run vsm_reply ;;
    monitor)
      crit subscribe vsm vsm_run
      crit subscribe 'vsm.run.*' vsm_status vsm_trace ;;
  esac
  printf '        <subscribe><topics><topic>vsm_*</topic></topics></subscribe>\n'
}

names=(coordinator relay injector monitor)
for id in $ids; do names+=("node-$id"); done
for name in "${names[@]}"; do
  d=$dir/$name
  mkdir -p "$d"
  ossl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$d/key.pem"
  ossl req -new -key "$d/key.pem" -subj "/O=$org/CN=$name" -out "$d/req.csr"
  printf 'basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature,keyAgreement\n' >"$d/ext.cnf"
  ossl x509 -req -in "$d/req.csr" -CA "$ca/ca.pem" -CAkey "$ca/ca.key" -set_serial "0x$(openssl rand -hex 8)" \
    -days "$days" -sha256 -extfile "$d/ext.cnf" -out "$d/cert.pem"
  rm -f "$d/req.csr" "$d/ext.cnf"
  subject=$(subject_of "$d/cert.pem")
  {
    cat <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<!-- vsmsync permissions for $name (made by make_credentials.sh): see docs/security.md -->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="$name">
      <subject_name>$subject</subject_name>
      <validity><not_before>$not_before</not_before><not_after>$not_after</not_after></validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>230</max></id_range></domains>
EOF
    rules_for "$name"
    cat <<EOF
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
EOF
  } >"$d/permissions.xml"
  sign "$d/permissions.xml"

  # The loopback config with this identity's <Security> section inserted before </Domain>.
  security=$(
    cat <<EOF
    <!-- DDS Security for $name (made by make_credentials.sh) -->
    <Security>
      <Authentication>
        <Library path="$PLUGIN_DIR/libdds_security_auth.so" initFunction="init_authentication" finalizeFunction="finalize_authentication"/>
        <IdentityCA>file:$ca/ca.pem</IdentityCA>
        <IdentityCertificate>file:$d/cert.pem</IdentityCertificate>
        <PrivateKey>file:$d/key.pem</PrivateKey>
      </Authentication>
      <AccessControl>
        <Library path="$PLUGIN_DIR/libdds_security_ac.so" initFunction="init_access_control" finalizeFunction="finalize_access_control"/>
        <PermissionsCA>file:$ca/ca.pem</PermissionsCA>
        <Governance>file:$dir/governance.p7s</Governance>
        <Permissions>file:$d/permissions.p7s</Permissions>
      </AccessControl>
      <Cryptographic>
        <Library path="$PLUGIN_DIR/libdds_security_crypto.so" initFunction="init_crypto" finalizeFunction="finalize_crypto"/>
      </Cryptographic>
    </Security>
EOF
  )
  SECURITY=$security awk '/<\/Domain>/ { print ENVIRON["SECURITY"] } { print }' "$LOOPBACK_XML" >"$d/cyclonedds.xml"
done
# Certificates, documents and configs may be read by anyone; the keys stay private (umask 077).
chmod 644 "$ca/ca.pem" "$dir"/governance.* "$dir"/*/cert.pem "$dir"/*/permissions.* "$dir"/*/cyclonedds.xml
chmod 755 "$dir" "$ca" "${names[@]/#/$dir/}"
echo "$prog: credentials for ${names[*]} in $dir" >&2
