// Command-line parsing shared by every relume program: declared options with
// help text, strict values, and one place that turns exceptions into the
// one-line error and exit code the programs promise.
#pragma once

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace relume::cli {

class Args {
  public:
    Args(std::string program, std::string synopsis);

    // An option that takes a value ("--spp N"). `repeatable` allows it more than once.
    void value(const std::string& name, const std::string& metavar, const std::string& help,
               bool repeatable = false);
    // An option without a value ("--png").
    void flag(const std::string& name, const std::string& help);
    // Positional argument names (in order), for the usage line.
    void positional(const std::string& name, const std::string& help);
    // The last positional argument may be given once or more ("SHARD...").
    void lastPositionalRepeats() { lastRepeats_ = true; }

    // Parses argv. Returns false when --help was given (usage printed to stdout).
    // Throws UsageError for unknown options, missing values, repeats, and a
    // wrong number of positional arguments.
    bool parse(int argc, const char* const* argv);

    bool has(const std::string& name) const;
    std::string get(const std::string& name, const std::string& fallback = "") const;
    std::vector<std::string> all(const std::string& name) const;
    const std::vector<std::string>& positionals() const { return positionals_; }

    double number(const std::string& name, double fallback) const;
    // A number within [min, max] (UsageError otherwise).
    double number(const std::string& name, double fallback, double min, double max) const;
    long integer(const std::string& name, long fallback, long min, long max) const;

    std::string usage() const;

  private:
    struct Option {
        std::string name, metavar, help;
        bool takesValue = false, repeatable = false;
    };
    std::string program_, synopsis_;
    std::vector<Option> options_;
    std::vector<std::pair<std::string, std::string>> positionalHelp_;
    std::map<std::string, std::vector<std::string>> values_;
    std::vector<std::string> positionals_;
    bool lastRepeats_ = false;
};

// Runs `body`, turning any exception into "PROGRAM: error: MESSAGE" on stderr
// and exit code 1 (2 for usage errors; std::bad_alloc says "out of memory").
// Returns body's exit code otherwise.
int guardedMain(const std::string& program, const std::function<int()>& body);

// Whether stderr is a terminal (progress bars) or a log file (periodic lines).
bool stderrIsTerminal();

}  // namespace relume::cli
