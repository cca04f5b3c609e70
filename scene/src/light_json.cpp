#include "relume/scene/light_json.h"

#include <algorithm>
#include <sstream>

#include "relume/core/error.h"
#include "relume/core/memory.h"
#include "relume/core/parse.h"

namespace relume {

void requireKnownFields(const nlohmann::json& object, const std::vector<std::string>& known,
                        const std::string& path, const std::string& element) {
    for (const auto& item : object.items()) {
        if (std::find(known.begin(), known.end(), item.key()) != known.end()) continue;
        std::string list;
        for (const std::string& k : known) list += (list.empty() ? "" : ", ") + k;
        // The name as JSON writes it (control characters escaped: one line), unquoted.
        const std::string name = nlohmann::json(item.key()).dump();
        throw FileError(path, element,
                        "unknown field '" + parse::quoted(name.substr(1, name.size() - 2)) +
                            "' (known: " + list + ")");
    }
}

nlohmann::json readJsonArray(const std::string& path, const std::string& arrayName) {
    // Sized before it is parsed: a JSON document takes a multiple of its size.
    const std::string text = readTextFile(path, kJsonBytesPerByte, "JSON");
    nlohmann::json j;
    try {
        j = nlohmann::json::parse(text);
    } catch (const nlohmann::json::exception& e) {
        throw FileError(path, "JSON", e.what());
    }
    if (!j.is_object() || !j.contains(arrayName) || !j[arrayName].is_array() ||
        j[arrayName].empty())
        throw FileError(
            path, arrayName,
            "expected {\"" + arrayName + "\": [{\"pos\": [x,y,z]}, ...]} with at least one entry");
    requireKnownFields(j, {arrayName}, path, "file");
    return j[arrayName];
}

PunctualLight lightFromJson(const nlohmann::json& object, const std::string& path,
                            const std::string& element) {
    if (!object.is_object() || !object.contains("pos"))
        throw FileError(path, element, "needs \"pos\": [x, y, z]");
    requireKnownFields(object, {"pos", "color", "intensity", "spot"}, path, element);
    // Re-expressed in the command-line syntax, so both share one validation.
    std::ostringstream spec;
    auto list = [&](const char* key, size_t n) {
        if (!object.contains(key)) return;
        const auto& a = object[key];
        if (!a.is_array() || a.size() != n)
            throw FileError(path, element + "." + key,
                            "expected " + std::to_string(n) + " numbers");
        spec << " " << key << "=";
        for (size_t k = 0; k < n; ++k) {
            if (!a[k].is_number()) throw FileError(path, element + "." + key, "expected numbers");
            spec.precision(9);
            spec << (k ? "," : "") << a[k].get<double>();
        }
    };
    list("pos", 3);
    list("color", 3);
    list("spot", 5);
    if (object.contains("intensity")) {
        if (!object["intensity"].is_number())
            throw FileError(path, element + ".intensity", "expected a number (W/sr)");
        spec << " intensity=" << object["intensity"].get<double>();
    }
    try {
        return parseLightSpec(spec.str(), element);
    } catch (const UsageError& e) {
        // The spec parser names "ELEMENT field: message"; the file error names the same.
        const std::string what = e.what();
        throw FileError(path, e.option(),
                        what.substr(std::min(what.size(), e.option().size() + 2)));
    }
}

}  // namespace relume
