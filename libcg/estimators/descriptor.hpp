// An estimator's options, declared once: each option's key, type, check, help and unit, with its
// default taken from the library's options struct. The command line (tools/options.hpp), the
// scene sections of cg analyze, the Python keywords and the option tables of docs/guide.md are
// all made from these, so that a default is written in one place and every interface checks a
// value with the same words.
#pragma once

#include <nlohmann/json.hpp>

#include <functional>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace cg::estimators {

/// What an option's value is; it fixes how the command line and a scene write it.
enum class OptionType {
    flag,      ///< true or false (command line: the flag alone)
    count,     ///< a whole number of at least `least`
    counts,    ///< whole numbers (command line: "24,20" or the option repeated; scene: a list)
    number,    ///< a finite number (above 0 with `positive`)
    numbers,   ///< finite numbers, `size` of them when size > 0
    text,      ///< any text
    texts,     ///< several texts (command line: the option repeated)
    choice,    ///< one of `choices`
    interval,  ///< START:END (command line), [START, END] (scene)
    intervals, ///< LO:HI per component (command line, repeated), [lo, hi, lo, hi, ...] (scene)
    vectors,   ///< lists of numbers (command line "1,1,0", repeated; scene [[1, 1, 0]])
};

/// The type's name as `cg options --json` and the Python module give it ("counts", ...).
const char* type_name(OptionType t);

struct OptionSpec {
    std::string key; ///< the scene key and Python keyword (snake_case)
    OptionType type = OptionType::text;
    std::string help;      ///< one sentence, no trailing period
    std::string unit;      ///< of the value ("frames", "time"), or empty
    std::string flag;      ///< the command line's flag; empty: "--" + key with '-' for '_'
    long long least = 0;   ///< count(s): the smallest allowed
    bool positive = false; ///< number(s): above 0
    std::size_t size = 0;  ///< numbers: exactly this many (0: any, at least one)
    bool distinct = false; ///< counts: no value twice (lags, where a repeat would go unseen)
    std::vector<std::string> choices;
    std::string automatic;        ///< what the default (null, 0 or empty) means, e.g. "frames / 10"
    bool required = false;        ///< must be given (where its estimator runs)
    nlohmann::json default_value; ///< from the options struct (null: none / automatic)

    OptionSpec& in_unit(std::string u) { return unit = std::move(u), *this; }
    OptionSpec& flag_is(std::string f) { return flag = std::move(f), *this; }
    OptionSpec& at_least(long long n) { return least = n, *this; }
    OptionSpec& above_zero() { return positive = true, *this; }
    OptionSpec& exactly(std::size_t n) { return size = n, *this; }
    OptionSpec& one_of(std::vector<std::string> c) { return choices = std::move(c), *this; }
    OptionSpec& otherwise(std::string what) { return automatic = std::move(what), *this; }
    OptionSpec& needed() { return required = true, *this; }
    OptionSpec& each_once() { return distinct = true, *this; }

    std::string cli_flag() const;
    /// What a value must be, as errors say it: "a whole number of at least 1".
    std::string expects() const;
    /// Whether the default is "not given" (null, empty, or a 0 that `automatic` explains): the
    /// Python signature shows None, the docs the `automatic` text.
    bool default_unset() const;
    /// The default as the docs write it ("20", "1,2,3,4", "automatic: frames / 10").
    std::string default_text() const;
};

/// An option: its key, type and help; the rest by the setters above
/// (`opt("lags", OptionType::counts, "Lags").in_unit("frames").at_least(1)`).
inline OptionSpec opt(std::string key, OptionType type, std::string help) {
    OptionSpec s;
    s.key = std::move(key);
    s.type = type;
    s.help = std::move(help);
    return s;
}

/// Checks a value from a scene, JSON or Python against its spec and returns it in canonical form
/// (a single count of `counts` as a list of one). Throws InputError "WHERE VALUE: EXPECTS".
nlohmann::json check(const OptionSpec& spec, const nlohmann::json& value, const std::string& where);
/// Parses the command line's text(s) of an option (one per occurrence), then checks them.
nlohmann::json parse(const OptionSpec& spec, const std::vector<std::string>& texts,
                     const std::string& where);

/// An estimator as the interfaces see it: its scene section's name and its options.
struct Descriptor {
    std::string name;    ///< the scene section: histogram, drift, kramers_moyal, ...
    std::string summary; ///< one line
    std::vector<OptionSpec> options;
    bool in_scenes = true; ///< a section of cg analyze's scenes (else a subcommand's only)
    std::string command;   ///< the subcommand, where the name is not one

    const OptionSpec* find(const std::string& key) const;
    /// {key: default} of every option.
    nlohmann::json defaults() const;
    /// The option table of the docs: key, command line, type, default, meaning.
    std::string markdown() const;
};

/// Every estimator's descriptor, in the order of the docs.
const std::vector<const Descriptor*>& descriptors();
const Descriptor* find_descriptor(const std::string& name);

namespace detail {
template <class T> struct is_optional : std::false_type {};
template <class T> struct is_optional<std::optional<T>> : std::true_type {};
template <class T> nlohmann::json to_value(const T& v) {
    if constexpr (is_optional<T>::value)
        return v ? nlohmann::json(*v) : nlohmann::json();
    else
        return nlohmann::json(v);
}
template <class T> void from_value(const nlohmann::json& j, T& out) {
    if constexpr (is_optional<T>::value) {
        if (j.is_null())
            out.reset();
        else
            out = j.get<typename T::value_type>();
    } else {
        out = j.get<T>();
    }
}
} // namespace detail

/// A descriptor bound to the library's options struct O: defaults are read from O{} and
/// make() fills an O from checked values.
template <class O> class Schema : public Descriptor {
  public:
    Schema(std::string name_, std::string summary_) {
        name = std::move(name_);
        summary = std::move(summary_);
    }

    /// An option stored in a member of O (or of a base of O); its default is O{}'s.
    template <class T, class C> Schema& add(T C::*member, OptionSpec spec) {
        static_assert(std::is_base_of_v<C, O>);
        const O defaults{};
        spec.default_value = detail::to_value(defaults.*member);
        options.push_back(std::move(spec));
        set_.push_back(
            [member](O& o, const nlohmann::json& v) { detail::from_value(v, o.*member); });
        return *this;
    }
    /// An option stored where `at` points in O (a member of a member: [](O& o) -> auto& {
    /// return o.spec.kind; }); its default is O{}'s.
    template <class At> Schema& add_at(At at, OptionSpec spec) {
        O defaults{};
        spec.default_value = detail::to_value(at(defaults));
        options.push_back(std::move(spec));
        set_.push_back([at](O& o, const nlohmann::json& v) { detail::from_value(v, at(o)); });
        return *this;
    }
    /// An option with its own setter (a value stored in another form), default `dflt`.
    Schema& add(OptionSpec spec, nlohmann::json dflt,
                std::function<void(O&, const nlohmann::json&)> set) {
        spec.default_value = std::move(dflt);
        options.push_back(std::move(spec));
        set_.push_back(std::move(set));
        return *this;
    }

    /// O from `values`, an object of values already checked (keys absent keep O{}'s defaults).
    O make(const nlohmann::json& values) const {
        O o{};
        for (std::size_t i = 0; i < options.size(); ++i) {
            auto it = values.find(options[i].key);
            if (it != values.end()) set_[i](o, *it);
        }
        return o;
    }

  private:
    std::vector<std::function<void(O&, const nlohmann::json&)>> set_;
};

/// The bins and range every binned estimator takes, in one form: `bins` per component (one
/// value: the same for all) and `range` as lo, hi per component (empty: the data's range).
template <class O> void add_bin_options(Schema<O>& s, const char* what = "") {
    s.add(&O::bins, opt("bins", OptionType::counts,
                        std::string("Bins per component") + what + " (one value for all)")
                        .at_least(1));
    s.add(&O::range, opt("range", OptionType::intervals, "LO:HI of the bins per component")
                         .otherwise("the data's range"));
}

/// stream_above: the megabytes above which cg omega, drift, average, km, kinetics and analyze
/// read a trajectory twice in chunks rather than hold its series.
template <class O> void add_stream_option(Schema<O>& s) {
    s.add(&O::stream_above,
          opt("stream_above", OptionType::count,
              "cg omega, drift, average, km and kinetics of a trajectory: the megabytes its "
              "series may take held whole (X, with Ẋ for drift and km, the columns for "
              "average; 8 bytes a value); a larger one is read twice in chunks, in memory flat "
              "in its length (0: always). A scene streams above the smallest of its sections'"));
}

} // namespace cg::estimators
