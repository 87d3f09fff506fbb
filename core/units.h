#pragma once
// Unit conversions. Internally everything is SI (metres, seconds, radians);
// feet appear only at the NGSIM boundary.

namespace iaknn::units {

inline constexpr double kMetresPerFoot = 0.3048;
inline constexpr double kFeetPerMetre = 1.0 / kMetresPerFoot;
inline constexpr double kPi = 3.14159265358979323846;

inline constexpr double feetToMetres(double ft) { return ft * kMetresPerFoot; }
inline constexpr double metresToFeet(double m) { return m * kFeetPerMetre; }
inline constexpr double degToRad(double deg) { return deg * kPi / 180.0; }
inline constexpr double radToDeg(double rad) { return rad * 180.0 / kPi; }

// SUMO angles are degrees clockwise from north (+y); we use radians
// counter-clockwise from +x, so a vehicle driving along +x has heading 0.
inline constexpr double sumoAngleToHeadingRad(double sumo_deg) { return degToRad(90.0 - sumo_deg); }

}  // namespace iaknn::units
