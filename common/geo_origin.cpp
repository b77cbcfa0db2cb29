#include "common/geo_origin.h"

#include <cctype>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/error.h"

namespace viewtour {

GeoOrigin ParseGeoOrigin(const std::string& text) {
  auto fail = [&](const std::string& why) {
    return UsageError("--geo_origin: '" + text + "' " + why +
                      ", expected LAT,LON,ALT or {lat: .., lon: .., alt: ..} in degrees and metres");
  };
  std::vector<double> v;
  nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (!j.is_discarded() && j.is_object()) {
    if (!j.contains("lat") || !j.contains("lon")) throw fail("lacks lat or lon");
    try {
      v = {j.at("lat").get<double>(), j.at("lon").get<double>(),
           j.contains("alt") ? j.at("alt").get<double>() : 0.0};
    } catch (const nlohmann::json::exception&) {
      throw fail("has a non-numeric value");
    }
  } else if (!j.is_discarded() && j.is_array()) {
    for (const auto& e : j) {
      if (!e.is_number()) throw fail("has a non-numeric value");
      v.push_back(e.get<double>());
    }
  } else {
    std::stringstream ss(text);
    std::string item;
    while (std::getline(ss, item, ',')) {
      try {
        size_t used = 0;
        v.push_back(std::stod(item, &used));
        while (used < item.size() && std::isspace(static_cast<unsigned char>(item[used]))) ++used;
        if (used != item.size()) throw fail("has a non-numeric value");
      } catch (const std::logic_error&) {
        throw fail("has a non-numeric value");
      }
    }
  }
  if (v.size() == 2) v.push_back(0.0);
  if (v.size() != 3) throw fail("does not have 2 or 3 numbers");
  if (!(v[0] >= -90 && v[0] <= 90) || !(v[1] >= -180 && v[1] <= 180) || !std::isfinite(v[2])) {
    throw fail("is out of range (latitude -90..90, longitude -180..180)");
  }
  return {v[0], v[1], v[2]};
}

}  // namespace viewtour
