#include "common/options.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "common/error.h"

namespace viewtour {

std::string OptionTypeName(OptionType type) {
  switch (type) {
    case OptionType::kBool: return "bool";
    case OptionType::kInt: return "int";
    case OptionType::kDouble: return "double";
    case OptionType::kString: return "string";
    case OptionType::kDoubleList: return "double_list";
    case OptionType::kJson: return "json";
    case OptionType::kInputPath: return "input";
    case OptionType::kOutputPath: return "output";
  }
  return "?";
}

Options& Options::Add(OptionSpec spec) {
  for (const auto& s : specs_) {
    if (s.name == spec.name) throw Error("options: '" + spec.name + "' declared twice");
  }
  if (!spec.default_value.is_null()) values_[spec.name] = spec.default_value;
  specs_.push_back(std::move(spec));
  return *this;
}

Options& Options::AddBool(const std::string& name, bool def, const std::string& help,
                          bool affects_output) {
  OptionSpec s;
  s.name = name, s.type = OptionType::kBool, s.default_value = def, s.help = help;
  s.affects_output = affects_output;
  return Add(std::move(s));
}

Options& Options::AddInt(const std::string& name, long long def, std::optional<double> min,
                         std::optional<double> max, const std::string& help,
                         bool affects_output) {
  OptionSpec s;
  s.name = name, s.type = OptionType::kInt, s.default_value = def, s.min = min, s.max = max;
  s.help = help, s.affects_output = affects_output;
  return Add(std::move(s));
}

Options& Options::AddDouble(const std::string& name, double def, std::optional<double> min,
                            std::optional<double> max, const std::string& help,
                            bool affects_output) {
  OptionSpec s;
  s.name = name, s.type = OptionType::kDouble, s.default_value = def, s.min = min, s.max = max;
  s.help = help, s.affects_output = affects_output;
  return Add(std::move(s));
}

Options& Options::AddString(const std::string& name, const std::string& def,
                            std::vector<std::string> choices, const std::string& help,
                            bool affects_output) {
  OptionSpec s;
  s.name = name, s.type = OptionType::kString, s.default_value = def;
  s.choices = std::move(choices), s.help = help, s.affects_output = affects_output;
  return Add(std::move(s));
}

Options& Options::AddDoubleList(const std::string& name, std::vector<double> def,
                                std::optional<double> min, std::optional<double> max,
                                const std::string& help, bool affects_output) {
  OptionSpec s;
  s.name = name, s.type = OptionType::kDoubleList, s.default_value = def, s.min = min;
  s.max = max, s.help = help, s.affects_output = affects_output;
  return Add(std::move(s));
}

Options& Options::AddJson(const std::string& name, nlohmann::json def, const std::string& help,
                          bool affects_output) {
  OptionSpec s;
  s.name = name, s.type = OptionType::kJson, s.default_value = std::move(def), s.help = help;
  s.affects_output = affects_output;
  return Add(std::move(s));
}

Options& Options::AddInput(const std::string& role, const std::string& help, bool required) {
  OptionSpec s;
  s.name = role, s.type = OptionType::kInputPath, s.help = help, s.affects_output = false;
  s.required = required;
  return Add(std::move(s));
}

Options& Options::AddOutput(const std::string& help) {
  OptionSpec s;
  s.name = "output", s.type = OptionType::kOutputPath, s.help = help, s.affects_output = false;
  s.required = true;
  return Add(std::move(s));
}

const OptionSpec& Options::Spec(const std::string& name) const {
  for (const auto& s : specs_) {
    if (s.name == name) return s;
  }
  // Suggest the closest names to help with typos.
  std::string known;
  for (const auto& s : specs_) known += (known.empty() ? "" : ", ") + s.name;
  throw UsageError(stage_ + ": unknown option '" + name + "' (known: " + known + ")");
}

bool Options::Has(const std::string& name) const {
  return std::any_of(specs_.begin(), specs_.end(),
                     [&](const OptionSpec& s) { return s.name == name; });
}

bool Options::IsSet(const std::string& name) const {
  return std::find(explicitly_set_.begin(), explicitly_set_.end(), name) !=
         explicitly_set_.end();
}

const nlohmann::json& Options::Get(const std::string& name) const {
  Spec(name);
  auto it = values_.find(name);
  if (it == values_.end()) {
    static const nlohmann::json kNull;
    return kNull;
  }
  return *it;
}

namespace {
bool ParseNumber(const std::string& text, double* out) {
  if (text.empty()) return false;
  try {
    size_t used = 0;
    double v = std::stod(text, &used);
    if (used != text.size()) return false;
    *out = v;
    return true;
  } catch (...) {
    return false;
  }
}

std::string Trim(const std::string& s) {
  size_t b = s.find_first_not_of(" \t"), e = s.find_last_not_of(" \t");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}
}  // namespace

nlohmann::json Options::Convert(const OptionSpec& spec, const std::string& text) const {
  const std::string flag = "--" + spec.name;
  switch (spec.type) {
    case OptionType::kBool:
      if (text == "true" || text == "1" || text == "yes" || text == "on") return true;
      if (text == "false" || text == "0" || text == "no" || text == "off") return false;
      throw UsageError(flag + ": '" + text + "' is not a boolean, expected true or false");
    case OptionType::kInt: {
      double v;
      if (!ParseNumber(text, &v) || v != std::floor(v)) {
        throw UsageError(flag + ": '" + text + "' is not an integer");
      }
      return static_cast<long long>(v);
    }
    case OptionType::kDouble: {
      double v;
      if (!ParseNumber(text, &v)) throw UsageError(flag + ": '" + text + "' is not a number");
      return v;
    }
    case OptionType::kDoubleList: {
      std::string body = Trim(text);
      if (!body.empty() && body.front() == '[') {
        if (body.back() != ']') throw UsageError(flag + ": '" + text + "' is not a list");
        body = body.substr(1, body.size() - 2);
      }
      nlohmann::json list = nlohmann::json::array();
      std::stringstream ss(body);
      std::string item;
      while (std::getline(ss, item, ',')) {
        double v;
        if (!ParseNumber(Trim(item), &v)) {
          throw UsageError(flag + ": '" + item + "' in '" + text + "' is not a number");
        }
        list.push_back(v);
      }
      return list;
    }
    case OptionType::kJson: {
      nlohmann::json v = nlohmann::json::parse(text, nullptr, false);
      if (v.is_discarded()) return text;  // a bare word such as auto
      return v;
    }
    case OptionType::kString:
    case OptionType::kInputPath:
    case OptionType::kOutputPath:
      return text;
  }
  return text;
}

void Options::Check(const OptionSpec& spec, const nlohmann::json& value) const {
  const std::string flag = "--" + spec.name;
  auto check_bounds = [&](double v) {
    if (!std::isfinite(v)) throw UsageError(flag + ": " + std::to_string(v) + " is not finite");
    if (spec.min && v < *spec.min) {
      throw UsageError(flag + ": " + nlohmann::json(v).dump() + " is below the minimum " +
                       nlohmann::json(*spec.min).dump());
    }
    if (spec.max && v > *spec.max) {
      throw UsageError(flag + ": " + nlohmann::json(v).dump() + " is above the maximum " +
                       nlohmann::json(*spec.max).dump());
    }
  };
  switch (spec.type) {
    case OptionType::kBool:
      if (!value.is_boolean()) throw UsageError(flag + ": expected true or false");
      break;
    case OptionType::kInt:
      if (!value.is_number_integer()) throw UsageError(flag + ": expected an integer");
      check_bounds(value.get<double>());
      break;
    case OptionType::kDouble:
      if (!value.is_number()) throw UsageError(flag + ": expected a number");
      check_bounds(value.get<double>());
      break;
    case OptionType::kDoubleList:
      if (!value.is_array()) throw UsageError(flag + ": expected a list of numbers");
      for (const auto& v : value) {
        if (!v.is_number()) throw UsageError(flag + ": expected a list of numbers");
        check_bounds(v.get<double>());
      }
      break;
    case OptionType::kString:
      if (!value.is_string()) throw UsageError(flag + ": expected a string");
      if (!spec.choices.empty() &&
          std::find(spec.choices.begin(), spec.choices.end(), value.get<std::string>()) ==
              spec.choices.end()) {
        std::string list;
        for (const auto& c : spec.choices) list += (list.empty() ? "" : ", ") + c;
        throw UsageError(flag + ": '" + value.get<std::string>() + "' is not one of " + list);
      }
      break;
    case OptionType::kInputPath:
    case OptionType::kOutputPath:
      if (!value.is_string() || value.get<std::string>().empty()) {
        throw UsageError(flag + ": expected a path");
      }
      break;
    case OptionType::kJson:
      break;
  }
}

void Options::Set(const std::string& name, const nlohmann::json& value) {
  const OptionSpec& spec = Spec(name);
  nlohmann::json v = value;
  if (spec.type == OptionType::kDouble && v.is_number()) v = v.get<double>();
  if (spec.type == OptionType::kInt && v.is_number_float() &&
      v.get<double>() == std::floor(v.get<double>())) {
    v = static_cast<long long>(v.get<double>());
  }
  if (spec.type == OptionType::kDoubleList && v.is_array()) {
    for (auto& e : v) {
      if (e.is_number()) e = e.get<double>();
    }
  }
  Check(spec, v);
  values_[name] = v;
  if (!IsSet(name)) explicitly_set_.push_back(name);
}

void Options::Parse(const std::vector<std::string>& args) {
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (arg.rfind("--", 0) != 0 || arg.size() == 2) {
      throw UsageError(stage_ + ": unexpected argument '" + arg + "', expected --name value");
    }
    std::string name = arg.substr(2), text;
    bool have_value = false;
    if (auto eq = name.find('='); eq != std::string::npos) {
      text = name.substr(eq + 1), name = name.substr(0, eq), have_value = true;
    }
    const OptionSpec& spec = Spec(name);
    if (!have_value) {
      bool next_is_value = i + 1 < args.size() &&
                           (args[i + 1].rfind("--", 0) != 0 || args[i + 1].size() == 2);
      // Negative numbers look like flags only when they start with "--".
      if (spec.type == OptionType::kBool && !next_is_value) {
        text = "true";
      } else if (!next_is_value) {
        throw UsageError("--" + name + ": missing value");
      } else {
        text = args[++i];
      }
    }
    Set(name, Convert(spec, text));
  }
}

void Options::CheckRequired() const {
  for (const auto& s : specs_) {
    if (s.required && values_.find(s.name) == values_.end()) {
      throw UsageError(stage_ + ": --" + s.name + " is required (" + s.help + ")");
    }
  }
}

nlohmann::json Options::OutputParams() const {
  nlohmann::json out = nlohmann::json::object();
  for (const auto& s : specs_) {
    if (!s.affects_output) continue;
    auto it = values_.find(s.name);
    out[s.name] = it == values_.end() ? nlohmann::json() : *it;
  }
  return out;
}

nlohmann::json Options::AllValues() const {
  nlohmann::json out = nlohmann::json::object();
  for (const auto& s : specs_) {
    auto it = values_.find(s.name);
    out[s.name] = it == values_.end() ? nlohmann::json() : *it;
  }
  return out;
}

nlohmann::json Options::NonDefault() const {
  nlohmann::json out = nlohmann::json::object();
  for (const auto& s : specs_) {
    auto it = values_.find(s.name);
    if (it != values_.end() && *it != s.default_value) out[s.name] = *it;
  }
  return out;
}

nlohmann::json Options::Describe() const {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& s : specs_) {
    nlohmann::json d;
    d["name"] = s.name;
    d["type"] = OptionTypeName(s.type);
    d["default"] = s.default_value;
    d["min"] = s.min ? nlohmann::json(*s.min) : nlohmann::json();
    d["max"] = s.max ? nlohmann::json(*s.max) : nlohmann::json();
    d["choices"] = s.choices;
    d["help"] = s.help;
    d["affects_output"] = s.affects_output;
    d["required"] = s.required;
    out.push_back(d);
  }
  return out;
}

std::string Options::HelpText(const std::string& summary) const {
  std::ostringstream os;
  os << "usage: " << stage_ << " [--option value]...\n" << summary << "\n\noptions:\n";
  for (const auto& s : specs_) {
    os << "  --" << s.name << " <" << OptionTypeName(s.type) << ">";
    if (!s.default_value.is_null()) os << "  (default " << s.default_value.dump() << ")";
    if (s.required) os << "  (required)";
    os << "\n      " << s.help;
    if (s.min || s.max) {
      os << " [" << (s.min ? nlohmann::json(*s.min).dump() : "-inf") << ", "
         << (s.max ? nlohmann::json(*s.max).dump() : "inf") << "]";
    }
    if (!s.choices.empty()) {
      os << " {";
      for (size_t i = 0; i < s.choices.size(); ++i) os << (i ? "|" : "") << s.choices[i];
      os << "}";
    }
    if (!s.affects_output && s.type != OptionType::kInputPath &&
        s.type != OptionType::kOutputPath) {
      os << " (does not change the output)";
    }
    os << "\n";
  }
  os << "  --help, --version, --print_config, --describe\n";
  return os.str();
}

}  // namespace viewtour
