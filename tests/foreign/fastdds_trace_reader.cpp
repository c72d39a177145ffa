/* fastdds_trace_reader: a foreign DDS client of a vsmsync run, written against eProsima Fast DDS
 * 2.x with types that fastddsgen generates from the project's own idl/vsm.idl (docs/protocol.md,
 * "Reading a run from your own program"; tests/integration/test_fastdds.sh).
 *
 *   fastdds_trace_reader --profile XML --domain D --run HEX [--topic trace|state]
 *                        [--partition P] [--seconds S] [--name NAME]
 *
 * It joins domain D with the participant profile "vsm_loopback" of XML (made by
 * tests/foreign/fastdds_profile.sh: loopback only, no multicast) and refuses to start if that
 * profile would use any other transport, interface or a multicast locator.
 *   trace: reads vsm_trace in partition vsm.run.<HEX> (reliable, transient-local, keep-last 256
 *          per node, as the coordinator writes it) and prints every row on stdout as
 *          trajectory.csv has it: t,node,theta,omega,theta_rel,z,u,p_m,p_e with %.17g, so the
 *          sorted output equals the file byte for byte when every double is the same. It also
 *          reads vsm_run (partition vsm) and ends 1 s after the run announces its end.
 *   state: a reader on a lockstep topic, which observers must not use: vsm_state in partition
 *          P (default vsm.run.<HEX>.*), reliable, volatile, keep-all; prints "vsm_state N" at
 *          the end (S seconds, or SIGTERM). The coordinator names it as a foreign endpoint.
 * On stderr: "participant NAME" for each participant discovered (vsmsync's carry names).
 * Exit status: 0 ok, 1 DDS error or the run's end not seen within S s (trace), 2 usage. */
#include <fastdds/dds/core/policy/QosPolicies.hpp>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/subscriber/qos/SubscriberQos.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>

#include "vsmPubSubTypes.h" /* fastddsgen idl/vsm.idl, at build time */

using namespace eprosima::fastdds::dds;
using eprosima::fastdds::rtps::UDPv4TransportDescriptor;
using eprosima::fastrtps::rtps::Locator_t;
using eprosima::fastrtps::rtps::LocatorList_t;
using eprosima::fastrtps::rtps::ParticipantDiscoveryInfo;

static volatile std::sig_atomic_t stop_flag = 0;
static void on_signal(int) { stop_flag = 1; }

static double now() {
  using namespace std::chrono;
  return duration<double>(steady_clock::now().time_since_epoch()).count();
}

class Names : public DomainParticipantListener {
public:
  void on_participant_discovery(DomainParticipant *, ParticipantDiscoveryInfo &&info) override {
    if (info.status == ParticipantDiscoveryInfo::DISCOVERED_PARTICIPANT)
      std::fprintf(stderr, "participant %s\n", info.info.m_participantName.c_str());
  }
};

static bool loopback_locators(const LocatorList_t &l, const char *what, std::string &why) {
  for (const Locator_t &x : l)
    if (x.kind != LOCATOR_KIND_UDPv4 || x.address[12] != 127 || x.address[13] != 0 ||
        x.address[14] != 0 || x.address[15] != 1) {
      why = std::string(what) + " has a locator that is not UDPv4 127.0.0.1";
      return false;
    }
  return true;
}

/* The transport is what keeps the traffic on this machine: check what the profile gave. */
static bool loopback_only(const DomainParticipantQos &q, std::string &why) {
  const auto &t = q.transport();
  if (t.use_builtin_transports) {
    why = "useBuiltinTransports is not false";
    return false;
  }
  if (t.user_transports.empty()) {
    why = "no user transport";
    return false;
  }
  for (const auto &d : t.user_transports) {
    auto *u = dynamic_cast<UDPv4TransportDescriptor *>(d.get());
    if (!u || u->interfaceWhiteList.size() != 1 || u->interfaceWhiteList[0] != "127.0.0.1") {
      why = "a transport that is not UDPv4 whitelisted to 127.0.0.1 only";
      return false;
    }
  }
  const auto &w = q.wire_protocol();
  if (!w.builtin.metatrafficMulticastLocatorList.empty() || !w.default_multicast_locator_list.empty()) {
    why = "a multicast locator";
    return false;
  }
  if (w.builtin.metatrafficUnicastLocatorList.empty() || w.default_unicast_locator_list.empty()) {
    why = "no explicit unicast locators (Fast DDS would add multicast ones)";
    return false;
  }
  return loopback_locators(w.builtin.metatrafficUnicastLocatorList, "metatrafficUnicastLocatorList", why) &&
         loopback_locators(w.default_unicast_locator_list, "defaultUnicastLocatorList", why) &&
         loopback_locators(w.builtin.initialPeersList, "initialPeersList", why);
}

static int usage() {
  std::fprintf(stderr, "usage: fastdds_trace_reader --profile XML --domain D --run HEX [--topic trace|state]\n"
                       "                            [--partition P] [--seconds S] [--name NAME]\n");
  return 2;
}

int main(int argc, char **argv) {
  std::string profile, topic = "trace", partition, name = "fastdds_trace_reader";
  long domain = -1;
  unsigned long run = 0;
  double seconds = 60;
  for (int i = 1; i < argc; i++) {
    const std::string a = argv[i];
    if (i + 1 >= argc)
      return usage();
    const char *v = argv[++i];
    char *end = nullptr;
    if (a == "--profile")
      profile = v;
    else if (a == "--domain")
      domain = std::strtol(v, &end, 10);
    else if (a == "--run")
      run = std::strtoul(v, &end, 16);
    else if (a == "--topic")
      topic = v;
    else if (a == "--partition")
      partition = v;
    else if (a == "--seconds")
      seconds = std::strtod(v, &end);
    else if (a == "--name")
      name = v;
    else
      return usage();
    if (end && *end)
      return usage();
  }
  if (profile.empty() || domain < 0 || domain > 229 || run == 0 || run > 0xffffffffUL ||
      (topic != "trace" && topic != "state") || !(seconds > 0))
    return usage();
  char run_part[32];
  std::snprintf(run_part, sizeof run_part, "vsm.run.%08lx", run);
  if (partition.empty())
    partition = topic == "trace" ? std::string(run_part) : std::string(run_part) + ".*";
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  DomainParticipantFactory *f = DomainParticipantFactory::get_instance();
  DomainParticipantQos pq;
  if (f->load_XML_profiles_file(profile) != ReturnCode_t::RETCODE_OK ||
      f->get_participant_qos_from_profile("vsm_loopback", pq) != ReturnCode_t::RETCODE_OK) {
    std::fprintf(stderr, "fastdds_trace_reader: error: %s: no participant profile vsm_loopback\n", profile.c_str());
    return 1;
  }
  std::string why;
  if (!loopback_only(pq, why)) {
    std::fprintf(stderr, "fastdds_trace_reader: error: %s: profile vsm_loopback is not loopback-only: %s\n",
                 profile.c_str(), why.c_str());
    return 1;
  }
  pq.name(name);
  Names names;
  DomainParticipant *p = f->create_participant((DomainId_t)domain, pq, &names, StatusMask::none());
  if (!p) {
    std::fprintf(stderr, "fastdds_trace_reader: error: cannot create a participant on domain %ld\n", domain);
    return 1;
  }
  TypeSupport trace_type(new vsm::TracePubSubType()), state_type(new vsm::StatePubSubType()),
      run_type(new vsm::RunInfoPubSubType());
  const bool tr = topic == "trace";
  TypeSupport &data_type = tr ? trace_type : state_type;
  data_type.register_type(p);
  run_type.register_type(p);
  /* type names as Cyclone's idlc gives them: "vsm::Trace", "vsm::State", "vsm::RunInfo" */
  Topic *t_data = p->create_topic(tr ? "vsm_trace" : "vsm_state", data_type.get_type_name(), TOPIC_QOS_DEFAULT);
  Topic *t_run = p->create_topic("vsm_run", run_type.get_type_name(), TOPIC_QOS_DEFAULT);
  SubscriberQos sq_data, sq_run;
  sq_data.partition().push_back(partition.c_str());
  sq_run.partition().push_back("vsm");
  Subscriber *s_data = t_data ? p->create_subscriber(sq_data) : nullptr;
  Subscriber *s_run = t_run ? p->create_subscriber(sq_run) : nullptr;
  DataReaderQos rq = DATAREADER_QOS_DEFAULT;
  rq.reliability().kind = RELIABLE_RELIABILITY_QOS;
  rq.resource_limits().max_samples = LENGTH_UNLIMITED;
  rq.resource_limits().max_instances = LENGTH_UNLIMITED;
  rq.resource_limits().max_samples_per_instance = LENGTH_UNLIMITED;
  if (tr) { /* the trace topic's QoS (docs/protocol.md) */
    rq.durability().kind = TRANSIENT_LOCAL_DURABILITY_QOS;
    rq.history().kind = KEEP_LAST_HISTORY_QOS;
    rq.history().depth = 256;
  } else { /* the lockstep QoS */
    rq.durability().kind = VOLATILE_DURABILITY_QOS;
    rq.history().kind = KEEP_ALL_HISTORY_QOS;
  }
  DataReaderQos runq = DATAREADER_QOS_DEFAULT; /* the handshake QoS */
  runq.reliability().kind = RELIABLE_RELIABILITY_QOS;
  runq.durability().kind = TRANSIENT_LOCAL_DURABILITY_QOS;
  runq.history().kind = KEEP_LAST_HISTORY_QOS;
  runq.history().depth = 1;
  DataReader *r_data = s_data ? s_data->create_datareader(t_data, rq) : nullptr;
  DataReader *r_run = s_run && tr ? s_run->create_datareader(t_run, runq) : nullptr;
  if (!r_data || (tr && !r_run)) {
    std::fprintf(stderr, "fastdds_trace_reader: error: cannot create the readers\n");
    p->delete_contained_entities();
    f->delete_participant(p);
    return 1;
  }
  if (tr)
    std::printf("t,node,theta,omega,theta_rel,z,u,p_m,p_e\n");
  std::fflush(stdout);

  const double t0 = now();
  double ended_at = -1;
  unsigned long long n = 0;
  int status = 0;
  vsm::Trace row;
  vsm::State state;
  vsm::RunInfo info;
  SampleInfo si;
  while (!stop_flag) {
    const double t = now();
    if (ended_at >= 0 && t > ended_at + 1.0)
      break; /* the run is over and its last rows are in */
    if (t > t0 + seconds) {
      if (tr) {
        std::fprintf(stderr, "fastdds_trace_reader: error: the end of run %08lx not seen within %g s\n", run, seconds);
        status = 1;
      }
      break;
    }
    r_data->wait_for_unread_message(eprosima::fastrtps::Duration_t(0, 100000000));
    if (tr) {
      while (r_data->take_next_sample(&row, &si) == ReturnCode_t::RETCODE_OK)
        if (si.valid_data && row.run() == run) {
          std::printf("%.17g,%u,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", row.t(), row.node(), row.theta(),
                      row.omega(), row.theta_rel(), row.z(), row.u(), row.p_m(), row.p_e());
          n++;
        }
      std::fflush(stdout);
      while (r_run->take_next_sample(&info, &si) == ReturnCode_t::RETCODE_OK)
        if (si.valid_data && info.run() == run && info.run_state() == 2 && ended_at < 0)
          ended_at = now();
    } else {
      while (r_data->take_next_sample(&state, &si) == ReturnCode_t::RETCODE_OK)
        if (si.valid_data && n++ == 0)
          std::fprintf(stderr, "fastdds_trace_reader: first vsm_state sample (node %u, step %lld)\n",
                       state.node(), (long long)state.step());
    }
  }
  if (!tr)
    std::printf("vsm_state %llu\n", n);
  std::fprintf(stderr, "fastdds_trace_reader: %llu %s samples\n", n, tr ? "trace" : "state");
  p->delete_contained_entities();
  f->delete_participant(p);
  return status;
}
