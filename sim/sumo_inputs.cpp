#include "sim/sumo_inputs.h"

#include <cmath>
#include <iomanip>
#include <random>
#include <sstream>

#include "core/atomic_file.h"
#include "core/build_config.h"
#include "core/error.h"
#include "core/names.h"

namespace iaknn::sim {
namespace {

double draw(std::mt19937_64& rng, const Distribution& d) {
  if (d.std <= 0.0) return d.mean;
  std::normal_distribution<double> n(d.mean, d.std);
  for (int i = 0; i < 100; ++i) {
    const double v = n(rng);
    if (v >= d.min && v <= d.max) return v;
  }
  return d.mean;
}

std::string num(double v, int precision = 3) {
  std::ostringstream o;
  o << std::fixed << std::setprecision(precision) << v;
  return o.str();
}

const char* sumoClass(VehicleClass c, bool hov) {
  switch (c) {
    case VehicleClass::kMotorcycle:
      return "motorcycle";
    case VehicleClass::kTruck:
      return "truck";
    case VehicleClass::kCar:
      return hov ? "hov" : "passenger";
  }
  return "passenger";
}

const char* guiShape(VehicleClass c) {
  switch (c) {
    case VehicleClass::kMotorcycle:
      return "motorcycle";
    case VehicleClass::kTruck:
      return "truck";
    case VehicleClass::kCar:
      return "passenger";
  }
  return "passenger";
}

std::string edgesOf(const RouteSpec& r) {
  std::string out;
  for (const auto& e : r.edges) out += (out.empty() ? "" : " ") + e;
  return out;
}

// The car-following model's own vType attributes, and the reaction time.
std::string carFollowAttributes(const DriverParams& d, double action_step_s, double step_s) {
  std::string a;
  if (d.car_follow_model == "Krauss") {
    a = "sigma=\"" + num(d.krauss_sigma, 3) + "\"";
  } else {
    a = "delta=\"" + num(d.idm_delta, 2) + "\"";
    if (d.car_follow_model == "EIDM" && d.eidm_sigma > 0.0) {
      const std::string e = num(d.eidm_sigma, 3);
      a += " sigmaerror=\"" + e + "\" sigmagap=\"" + e + "\" sigmaleader=\"" + e + "\"";
    }
  }
  // SUMO wants a whole number of steps.
  const double steps = std::round(action_step_s / step_s);
  if (steps >= 2.0) a += " actionStepLength=\"" + num(steps * step_s, 3) + "\"";
  return a;
}

// The lane width a lane change crosses: the first mainline edge's first lane.
double mainlineLaneWidth(const Network& net) {
  const NetEdge* e = net.reference_path.empty() ? nullptr : net.net->edge(net.reference_path[0]);
  return e && !e->lanes.empty() ? e->lanes[0].width_m : 3.2;
}

// routes.rou.xml's vehicle types: SUMO gives each vType one length and
// width, so types_per_class types are sampled per class; heterogeneous
// drivers come with them. speedFactor is drawn per vehicle by SUMO itself
// (normc).
void writeVehicleTypes(const Scenario& s, double lane_width_m, std::mt19937_64& rng,
                       std::ostringstream& r) {
  r << "  <vTypeDistribution id=\"mix\">\n";
  const DriverParams& d = s.drivers;
  // Its own stream, so a spread of durations leaves the other draws alone.
  std::mt19937_64 lateral_rng(s.seed * 0x9E3779B97F4A7C15ULL + 29);
  for (const auto& m : s.vehicle_mix) {
    for (int hov = 0; hov < 2; ++hov) {
      const bool is_hov = hov == 1;
      if (is_hov && (m.vclass != VehicleClass::kCar || s.hov_share <= 0.0)) continue;
      double share = m.share;
      if (m.vclass == VehicleClass::kCar) share *= is_hov ? s.hov_share : 1.0 - s.hov_share;
      if (share <= 0.0) continue;
      for (int k = 0; k < d.types_per_class; ++k) {
        const double length = draw(rng, m.length_m);
        const double width = draw(rng, m.width_m);
        const double accel =
            draw(rng, d.accel_mps2) * (m.vclass == VehicleClass::kTruck ? 0.6 : 1.0);
        const double decel = draw(rng, d.decel_mps2);
        const double tau = draw(rng, d.headway_s);
        const double min_gap = draw(rng, d.min_gap_m);
        const double action_step = draw(rng, d.action_step_s);
        // LC2013 crosses at maxSpeedLat where a type has one, else in the
        // global duration (no draw without a spread: the presets' types stay
        // as they were).
        std::string lateral;
        if (d.lane_change_model == "LC2013" && d.lane_change_duration_s.std > 0.0) {
          lateral = " maxSpeedLat=\"" +
                    num(lane_width_m / draw(lateral_rng, d.lane_change_duration_s), 3) + "\"";
        }
        r << "    <vType id=\"" << toString(m.vclass) << (is_hov ? "_hov" : "") << "_" << k
          << "\" vClass=\"" << sumoClass(m.vclass, is_hov) << "\" guiShape=\"" << guiShape(m.vclass)
          << "\" probability=\"" << num(share / d.types_per_class, 6) << "\" length=\""
          << num(length, 2) << "\" width=\"" << num(width, 2) << "\" minGap=\"" << num(min_gap, 2)
          << "\" maxSpeed=\"" << num(m.max_speed_mps, 2) << "\" accel=\"" << num(accel, 2)
          << "\" decel=\"" << num(decel, 2) << "\" emergencyDecel=\""
          << num(std::max(decel, 7.5), 2) << "\" tau=\"" << num(tau, 2) << "\" speedFactor=\"normc("
          << num(d.speed_factor.mean, 3) << "," << num(d.speed_factor.std, 3) << ","
          << num(d.speed_factor.min, 3) << "," << num(d.speed_factor.max, 3)
          << ")\" carFollowModel=\"" << d.car_follow_model << "\" "
          << carFollowAttributes(d, action_step, s.step_length_s) << " laneChangeModel=\""
          << d.lane_change_model << "\" lcKeepRight=\"" << num(d.lc_keep_right, 3)
          << "\" lcAssertive=\"" << num(d.lc_assertive, 3) << "\" lcCooperative=\""
          << num(d.lc_cooperative, 3) << "\" lcSpeedGain=\"" << num(d.lc_speed_gain, 3)
          << "\" lcStrategic=\"" << num(d.lc_strategic, 3) << "\" lcOvertakeRight=\""
          << num(d.lc_overtake_right, 3) << "\"" << lateral << "/>\n";
      }
    }
  }
  r << "  </vTypeDistribution>\n";
}

// routes.rou.xml's routes and flows: one flow per descriptor route, in its
// order.
void writeFlows(const Scenario& s, const Network& net, double end_time_s, std::ostringstream& r) {
  // One flow per descriptor route, in its order: a demand's through routes
  // share what its off-ramp routes do not take (the scenario's
  // offramp_share, split by the routes' shares).
  std::vector<std::pair<const RouteSpec*, double>> flows;
  for (const RouteSpec& route : net.routes) {
    const double demand_vph =
        route.demand == "onramp" ? s.demand.onramp_vph : s.demand.mainline_vph;
    int through = 0;
    bool exits = false;
    for (const RouteSpec& o : net.routes) {
      if (o.demand != route.demand) continue;
      through += o.offramp ? 0 : 1;
      exits = exits || o.offramp;
    }
    const double exit_share = exits ? s.demand.offramp_share : 0.0;
    flows.push_back({&route, route.offramp ? demand_vph * exit_share * route.share
                                           : demand_vph * (1.0 - exit_share) / through});
  }
  for (const auto& [route, vph] : flows) {
    r << "  <route id=\"" << xmlEscape(route->id) << "\" edges=\"" << xmlEscape(edgesOf(*route))
      << "\"/>\n";
  }
  for (const auto& [route, vph] : flows) {
    if (vph <= 0.0) continue;
    // Random (Poisson) arrivals: real demand is not a metronome.
    r << "  <flow id=\"" << xmlEscape(route->id) << "\" type=\"mix\" route=\""
      << xmlEscape(route->id) << "\" begin=\"0\" end=\"" << num(end_time_s, 1) << "\" period=\"exp("
      << num(vph / 3600.0, 6) << ")\" departLane=\"best\" departPos=\"base\" departSpeed=\""
      << xmlEscape(route->depart_speed) << "\"/>\n";
  }
}

// The closed loop's egos (drive): vehicles like any other, of one type with
// the drivers' mean parameters (what SUMO drives when the planner is
// `sumo`), entering on their route at the scenario's times.
void writeEgos(const Scenario& s, const Network& net, std::ostringstream& r) {
  const EgoConfig& e = s.ego;
  if (e.count <= 0) return;
  const DriverParams& d = s.drivers;
  const PlannerParams& p = e.params;
  r << "  <vType id=\"ego\" vClass=\"passenger\" color=\"1,0,1\" length=\"" << num(e.length_m, 2)
    << "\" width=\"" << num(e.width_m, 2) << "\" minGap=\"" << num(d.min_gap_m.mean, 2)
    << "\" accel=\"" << num(p.accel_max_mps2, 2) << "\" decel=\"" << num(p.decel_comfort_mps2, 2)
    << "\" emergencyDecel=\"" << num(p.decel_max_mps2, 2) << "\" tau=\"" << num(d.headway_s.mean, 2)
    << "\" speedFactor=\"" << num(p.desired_speed_factor, 3) << "\" carFollowModel=\""
    << d.car_follow_model << "\" " << carFollowAttributes(d, 0.0, s.step_length_s)
    << " laneChangeModel=\"" << d.lane_change_model << "\" lcKeepRight=\"" << num(d.lc_keep_right, 3)
    << "\"/>\n";
  std::string depart_speed = "desired";
  for (const RouteSpec& rs : net.routes) {
    if (rs.id == e.route) depart_speed = rs.depart_speed;
  }
  for (int k = 0; k < e.count; ++k) {
    r << "  <vehicle id=\"" << egoId(k) << "\" type=\"ego\" route=\"" << xmlEscape(e.route)
      << "\" depart=\"" << num(s.warmup_s + e.first_depart_s + k * e.interval_s, 2)
      << "\" departLane=\"best\" departPos=\"base\" departSpeed=\"" << xmlEscape(depart_speed)
      << "\"/>\n";
  }
}

// additional.add.xml: the bottleneck's variable speed sign.
std::string additionalXml(const Scenario& s, const Network& net) {
  std::ostringstream a;
  a << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<additional>\n";
  if (s.bottleneck_speed_mps > 0.0 && !net.bottleneck_edge.empty()) {
    const auto& lanes = net.net->edge(net.bottleneck_edge)->lanes;
    a << "  <variableSpeedSign id=\"bottleneck\" lanes=\"";
    for (std::size_t i = 0; i < lanes.size(); ++i) {
      a << (i ? " " : "") << xmlEscape(net.bottleneck_edge) << "_" << i;
    }
    a << "\">\n    <step time=\"0\" speed=\"" << num(s.bottleneck_speed_mps, 2)
      << "\"/>\n  </variableSpeedSign>\n";
  }
  a << "</additional>\n";
  return a.str();
}

}  // namespace

std::vector<std::string> SumoInputs::args() const {
  std::vector<std::string> out;
  for (const auto& [k, v] : options) {
    out.push_back(k);
    out.push_back(v);
  }
  return out;
}

SumoInputs writeSumoInputs(const Scenario& s, const std::filesystem::path& dir) {
  std::filesystem::create_directories(dir);
  const Network& net = network(s.network);
  SumoInputs in;
  in.routes_file = std::filesystem::absolute(dir / "routes.rou.xml");
  in.additional_file = std::filesystem::absolute(dir / "additional.add.xml");
  in.config_file = std::filesystem::absolute(dir / "scenario.sumocfg");
  // SUMO reads --route-files and --additional-files as comma-separated
  // lists: a ',' in the folder would split one path into two.
  if (in.routes_file.string().find(',') != std::string::npos) {
    throw InputError("cannot run SUMO in '" + std::filesystem::absolute(dir).string() +
                     "': SUMO splits file lists at ',', so its input folder cannot hold one; "
                     "choose an --out without ','");
  }
  in.end_time_s = s.warmup_s + s.duration_s;

  std::mt19937_64 rng(s.seed * 0x9E3779B97F4A7C15ULL + 17);  // the vehicle types' draws
  std::ostringstream r;
  r << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  r << "<!-- generated by iaknn " << kVersion << " from " << xmlCommentText(s.source.string())
    << ", seed " << s.seed << " -->\n<routes>\n";
  writeVehicleTypes(s, mainlineLaneWidth(net), rng, r);
  writeFlows(s, net, in.end_time_s, r);
  writeEgos(s, net, r);
  r << "</routes>\n";
  writeFileAtomically(in.routes_file, r.str());

  writeFileAtomically(in.additional_file, additionalXml(s, net));

  in.options = {
      {"--net-file", std::filesystem::absolute(net.netFile()).string()},
      {"--route-files", in.routes_file.string()},
      {"--additional-files", in.additional_file.string()},
      {"--begin", "0"},
      {"--end", num(in.end_time_s, 1)},
      {"--step-length", num(s.step_length_s, 3)},
      {"--seed", std::to_string(s.seed)},
      // The sublane model and LC2013's continuous changes exclude each other.
      s.drivers.lane_change_model == "SL2015"
          ? std::pair<std::string, std::string>{"--lateral-resolution",
                                                num(s.drivers.lateral_resolution_m, 2)}
          : std::pair<std::string, std::string>{"--lanechange.duration",
                                                num(s.drivers.lane_change_duration_s.mean, 2)},
      {"--collision.action", s.sumo.collision_action},
      {"--time-to-teleport", num(s.sumo.time_to_teleport_s, 1)},
      {"--no-step-log", "true"},
      {"--duration-log.disable", "true"},
      {"--no-warnings", "true"},
  };
  // Closed loop: a collision is bodies touching, not a gap below minGap.
  if (s.ego.count > 0) in.options.push_back({"--collision.mingap-factor", "0"});

  std::ostringstream c;
  c << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<!-- run: sumo -c "
    << xmlCommentText(in.config_file.string()) << " -->\n<configuration>\n";
  for (const auto& [k, v] : in.options) {
    c << "  <" << k.substr(2) << " value=\"" << xmlEscape(v) << "\"/>\n";
  }
  c << "</configuration>\n";
  writeFileAtomically(in.config_file, c.str());
  return in;
}

}  // namespace iaknn::sim
