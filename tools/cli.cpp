#include "cli.hpp"

#include <cctype>
#include <charconv>
#include <cstdio>
#include <sstream>

namespace alight::tools {
namespace {

template <class T>
bool parse_number(const std::string& s, T* out) {
  if (s.empty()) return false;
  const char* end = s.data() + s.size();
  auto [p, ec] = std::from_chars(s.data(), end, *out);
  return ec == std::errc() && p == end;
}

template <class T>
std::string to_text(T v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

}  // namespace

void Args::positional(std::string name, std::string help, std::string* out, bool required) {
  positionals_.push_back({std::move(name), "", std::move(help), "", true, required, false,
                          [out](const std::string& v) {
                            *out = v;
                            return true;
                          }});
}

void Args::option(std::string name, std::string metavar, std::string help, std::string* out) {
  options_.push_back({std::move(name), std::move(metavar), std::move(help), *out, true, false,
                      false, [out](const std::string& v) {
                        *out = v;
                        return true;
                      }});
}

void Args::option(std::string name, std::string metavar, std::string help, double* out) {
  options_.push_back({std::move(name), std::move(metavar), std::move(help), to_text(*out), true,
                      false, false, [out](const std::string& v) { return parse_number(v, out); }});
}

void Args::option(std::string name, std::string metavar, std::string help, int* out) {
  options_.push_back({std::move(name), std::move(metavar), std::move(help), to_text(*out), true,
                      false, false, [out](const std::string& v) { return parse_number(v, out); }});
}

void Args::option(std::string name, std::string metavar, std::string help, std::int64_t* out) {
  options_.push_back({std::move(name), std::move(metavar), std::move(help), to_text(*out), true,
                      false, false, [out](const std::string& v) { return parse_number(v, out); }});
}

void Args::option(std::string name, std::string metavar, std::string help,
                  std::vector<std::string>* out) {
  options_.push_back({std::move(name), std::move(metavar), std::move(help), "", true, false, false,
                      [out](const std::string& v) {
                        out->push_back(v);
                        return true;
                      }});
}

void Args::flag(std::string name, std::string help, bool* out) {
  options_.push_back(
      {std::move(name), "", std::move(help), "", false, false, false, [out](const std::string&) {
         *out = true;
         return true;
       }});
}

std::string Args::help_text() const {
  std::ostringstream os;
  os << "usage: " << usage_;
  for (const auto& p : positionals_)
    os << (p.required ? " " : " [") << p.name << (p.required ? "" : "]");
  if (!options_.empty()) os << " [options]";
  os << "\n\n" << description_ << "\n";
  if (!positionals_.empty()) {
    os << "\narguments:\n";
    for (const auto& p : positionals_) os << "  " << p.name << "\n      " << p.help << "\n";
  }
  os << "\noptions:\n";
  for (const auto& o : options_) {
    os << "  " << o.name << (o.metavar.empty() ? "" : " " + o.metavar) << "\n      " << o.help;
    if (!o.default_text.empty()) os << " (default: " << o.default_text << ")";
    os << "\n";
  }
  os << "  --help\n      show this help and exit\n";
  return os.str();
}

int Args::parse(int argc, char** argv) {
  std::size_t next_positional = 0;
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      std::fputs(help_text().c_str(), stdout);
      return 0;
    }
    if (arg.size() > 1 && arg[0] == '-' &&
        !(arg.size() > 1 && (std::isdigit(arg[1]) || arg[1] == '.'))) {
      std::string value;
      bool has_inline = false;
      if (auto eq = arg.find('='); eq != std::string::npos) {
        value = arg.substr(eq + 1);
        arg = arg.substr(0, eq);
        has_inline = true;
      }
      Spec* spec = nullptr;
      for (auto& o : options_)
        if (o.name == arg) spec = &o;
      if (!spec) {
        std::fprintf(stderr, "%s: unknown option '%s' (see --help)\n", usage_.c_str(), arg.c_str());
        return 2;
      }
      if (spec->takes_value && !has_inline) {
        if (i + 1 >= argc) {
          std::fprintf(stderr, "%s: option '%s' needs a value %s\n", usage_.c_str(), arg.c_str(),
                       spec->metavar.c_str());
          return 2;
        }
        value = argv[++i];
      }
      if (!spec->set(value)) {
        std::fprintf(stderr, "%s: option '%s': cannot use '%s' as %s\n", usage_.c_str(),
                     arg.c_str(), value.c_str(), spec->metavar.c_str());
        return 2;
      }
      spec->seen = true;
      continue;
    }
    if (next_positional >= positionals_.size()) {
      std::fprintf(stderr, "%s: unexpected argument '%s' (see --help)\n", usage_.c_str(),
                   arg.c_str());
      return 2;
    }
    positionals_[next_positional].set(arg);
    positionals_[next_positional++].seen = true;
  }
  for (const auto& p : positionals_) {
    if (p.required && !p.seen) {
      std::fprintf(stderr, "%s: missing argument %s (see --help)\n", usage_.c_str(),
                   p.name.c_str());
      return 2;
    }
  }
  return -1;
}

}  // namespace alight::tools
