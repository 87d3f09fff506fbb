#include "core/vehicle_state.h"

namespace iaknn {

const char* toString(VehicleClass c) {
  switch (c) {
    case VehicleClass::kMotorcycle: return "motorcycle";
    case VehicleClass::kCar: return "car";
    case VehicleClass::kTruck: return "truck";
  }
  return "unknown";
}

}  // namespace iaknn
