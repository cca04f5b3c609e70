#include "relume/core/cli.h"

#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <new>
#include <sstream>

#include <fmt/format.h>

#include "relume/core/error.h"
#include "relume/core/parse.h"
#include "relume/core/simd.h"

namespace relume::cli {

Args::Args(std::string program, std::string synopsis)
    : program_(std::move(program)), synopsis_(std::move(synopsis)) {
    flag("--help", "print this help and exit");
}

void Args::value(const std::string& name, const std::string& metavar, const std::string& help,
                 bool repeatable) {
    options_.push_back({name, metavar, help, true, repeatable});
}

void Args::flag(const std::string& name, const std::string& help) {
    options_.push_back({name, "", help, false, false});
}

void Args::positional(const std::string& name, const std::string& help) {
    positionalHelp_.emplace_back(name, help);
}

bool Args::parse(int argc, const char* const* argv) {
    for (int i = 1; i < argc; ++i) {
        std::string arg = argv[i];
        if (arg.size() > 1 && arg[0] == '-' &&
            !(arg.size() > 1 &&
              (std::isdigit(static_cast<unsigned char>(arg[1])) || arg[1] == '.'))) {
            std::string name = arg, inlineValue;
            bool hasInline = false;
            size_t eq = arg.find('=');
            if (arg.rfind("--", 0) == 0 && eq != std::string::npos) {
                name = arg.substr(0, eq);
                inlineValue = arg.substr(eq + 1);
                hasInline = true;
            }
            const Option* opt = nullptr;
            for (const auto& o : options_)
                if (o.name == name) opt = &o;
            if (!opt) throw UsageError(name, "unknown option (see " + program_ + " --help)");
            if (name == "--help") {
                std::cout << usage();
                return false;
            }
            if (values_.count(name) && !opt->repeatable)
                throw UsageError(name, "given more than once");
            if (opt->takesValue) {
                if (hasInline)
                    values_[name].push_back(inlineValue);
                else if (i + 1 < argc)
                    values_[name].push_back(argv[++i]);
                else
                    throw UsageError(name, "needs a value " + opt->metavar);
                // An empty value is never meant ("--light ''" would silently mean the scene's).
                if (values_[name].back().find_first_not_of(" \t") == std::string::npos)
                    throw UsageError(name, "needs a value " + opt->metavar + ", got an empty one");
            } else {
                if (hasInline) throw UsageError(name, "takes no value");
                values_[name].push_back("");
            }
        } else {
            positionals_.push_back(arg);
        }
    }
    const bool enough = lastRepeats_ && positionals_.size() >= positionalHelp_.size();
    if (positionals_.size() != positionalHelp_.size() && !enough) {
        std::string names;
        for (const auto& p : positionalHelp_) names += (names.empty() ? "" : " ") + p.first;
        throw UsageError(program_, "expected " + std::string(lastRepeats_ ? "at least " : "") +
                                       std::to_string(positionalHelp_.size()) + " argument(s) (" +
                                       names + "), got " + std::to_string(positionals_.size()) +
                                       " (see --help)");
    }
    return true;
}

bool Args::has(const std::string& name) const {
    return values_.count(name) > 0;
}

std::string Args::get(const std::string& name, const std::string& fallback) const {
    auto it = values_.find(name);
    return it == values_.end() ? fallback : it->second.back();
}

std::vector<std::string> Args::all(const std::string& name) const {
    auto it = values_.find(name);
    return it == values_.end() ? std::vector<std::string>{} : it->second;
}

double Args::number(const std::string& name, double fallback) const {
    return has(name) ? parse::number(get(name), name) : fallback;
}

double Args::number(const std::string& name, double fallback, double min, double max) const {
    if (!has(name)) return fallback;
    const double v = parse::number(get(name), name);
    if (!(v >= min && v <= max))
        throw UsageError(name, fmt::format("expected a number in [{:g}, {:g}], got {}", min, max,
                                           parse::quoted(get(name))));
    return v;
}

long Args::integer(const std::string& name, long fallback, long min, long max) const {
    return has(name) ? parse::integer(get(name), name, min, max) : fallback;
}

std::string Args::usage() const {
    std::ostringstream s;
    s << "usage: " << program_;
    for (const auto& p : positionalHelp_) s << " " << p.first;
    s << " [options]\n\n" << synopsis_ << "\n\n";
    for (const auto& p : positionalHelp_) s << "  " << p.first << "\n      " << p.second << "\n";
    s << "\noptions:\n";
    for (const auto& o : options_) {
        s << "  " << o.name;
        if (o.takesValue) s << " " << o.metavar;
        s << "\n      " << o.help << (o.repeatable ? " (repeatable)" : "") << "\n";
    }
    return s.str();
}

int guardedMain(const std::string& program, const std::function<int()>& body) {
    try {
        checkSimdEnvironment();
        return body();
    } catch (const UsageError& e) {
        std::fprintf(stderr, "%s: error: %s\n", program.c_str(), e.what());
        return 2;
    } catch (const std::bad_alloc&) {
        // Inputs are sized before they are read (relume/core/memory.h); what
        // still runs out, under a ulimit or beside other programs, says so.
        std::fprintf(stderr,
                     "%s: error: out of memory: an allocation failed (std::bad_alloc); the input "
                     "needs more memory than this process may take (free memory, ulimit -v)\n",
                     program.c_str());
        return 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "%s: error: %s\n", program.c_str(), e.what());
        return 1;
    }
}

bool stderrIsTerminal() {
    return isatty(STDERR_FILENO) == 1;
}

}  // namespace relume::cli
