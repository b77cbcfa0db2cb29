// One options registry per stage (SPEC §1, STYLE §3). Each option is declared once: its flag
// (--sample_spacing) equals its pipeline.yaml key and its params_json key; it carries a default,
// bounds or choices, help, and whether it changes the stage's output (which decides the runner's
// cache key and what goes into params_json). Unknown options are errors.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace viewtour {

enum class OptionType {
  kBool,        // --flag true|false (a bare --flag means true)
  kInt,         // integer
  kDouble,      // real number
  kString,      // free text or one of `choices`
  kDoubleList,  // "a,b,c" or JSON "[a,b,c]"
  kJson,        // any JSON value ("auto", [x,y,z], [[x,y,z],...]); given as JSON text
  kInputPath,   // an input file, named by role (--surface); hashed into inputs_json
  kOutputPath,  // the --output file or folder
};

struct OptionSpec {
  std::string name;
  OptionType type = OptionType::kDouble;
  nlohmann::json default_value;  // null = required (paths) or "unset"
  std::optional<double> min;     // inclusive bounds for numbers (each element for lists)
  std::optional<double> max;
  std::vector<std::string> choices;  // allowed values for kString
  std::string help;
  bool affects_output = true;  // false for threads, log level, paths, progress, ...
  bool required = false;
};

class Options {
 public:
  explicit Options(std::string stage) : stage_(std::move(stage)) {}

  // Declaration helpers; each returns *this for chaining.
  Options& Add(OptionSpec spec);
  Options& AddBool(const std::string& name, bool def, const std::string& help,
                   bool affects_output = true);
  Options& AddInt(const std::string& name, long long def, std::optional<double> min,
                  std::optional<double> max, const std::string& help, bool affects_output = true);
  Options& AddDouble(const std::string& name, double def, std::optional<double> min,
                     std::optional<double> max, const std::string& help,
                     bool affects_output = true);
  Options& AddString(const std::string& name, const std::string& def,
                     std::vector<std::string> choices, const std::string& help,
                     bool affects_output = true);
  Options& AddDoubleList(const std::string& name, std::vector<double> def,
                         std::optional<double> min, std::optional<double> max,
                         const std::string& help, bool affects_output = true);
  Options& AddJson(const std::string& name, nlohmann::json def, const std::string& help,
                   bool affects_output = true);
  Options& AddInput(const std::string& role, const std::string& help, bool required = true);
  Options& AddOutput(const std::string& help);

  // Parses "--name value" pairs (and "--name=value"). Throws UsageError naming the flag.
  // Positional arguments are refused. Returns the flags given without a value that are
  // handled by the caller (help, version, print_config, describe).
  void Parse(const std::vector<std::string>& args);
  // Sets one option from JSON (used by tests and by Parse); validates type and bounds.
  void Set(const std::string& name, const nlohmann::json& value);
  // Throws UsageError if a required option is missing.
  void CheckRequired() const;

  bool Has(const std::string& name) const;
  bool IsSet(const std::string& name) const;  // given explicitly, not the default
  const nlohmann::json& Get(const std::string& name) const;
  bool GetBool(const std::string& name) const { return Get(name).get<bool>(); }
  long long GetInt(const std::string& name) const { return Get(name).get<long long>(); }
  double GetDouble(const std::string& name) const { return Get(name).get<double>(); }
  std::string GetString(const std::string& name) const { return Get(name).get<std::string>(); }
  std::vector<double> GetDoubleList(const std::string& name) const {
    return Get(name).get<std::vector<double>>();
  }

  // Canonical resolved options that affect the output (sorted keys): the params_json.
  nlohmann::json OutputParams() const;
  // Every option's current value (for --print_config), paths included.
  nlohmann::json AllValues() const;
  // The options that differ from their defaults, for the start-of-run log line.
  nlohmann::json NonDefault() const;
  // The registry as JSON, for the runner: [{name,type,default,min,max,choices,help,affects_output}]
  nlohmann::json Describe() const;
  std::string HelpText(const std::string& summary) const;
  const std::string& stage() const { return stage_; }
  const std::vector<OptionSpec>& specs() const { return specs_; }

 private:
  const OptionSpec& Spec(const std::string& name) const;
  nlohmann::json Convert(const OptionSpec& spec, const std::string& text) const;
  void Check(const OptionSpec& spec, const nlohmann::json& value) const;

  std::string stage_;
  std::vector<OptionSpec> specs_;
  nlohmann::json values_ = nlohmann::json::object();
  std::vector<std::string> explicitly_set_;
};

std::string OptionTypeName(OptionType type);

}  // namespace viewtour
