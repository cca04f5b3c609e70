// Loads librelume_oiio.so on first use (oiio_module.h says why).
#include <dlfcn.h>

#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <string>

#include "oiio_module.h"

namespace relume::oiio_module {

namespace {

// The module lies beside librelume_core.so (the build puts them in one
// directory): found through the address of this very function.
std::string modulePath() {
    Dl_info info{};
    if (dladdr(reinterpret_cast<void*>(&modulePath), &info) && info.dli_fname)
        return (std::filesystem::path(info.dli_fname).parent_path() / "librelume_oiio.so").string();
    return "librelume_oiio.so";
}

}  // namespace

const Api& api() {
    static const Api* loaded = nullptr;
    static std::string failure;
    static std::once_flag once;
    std::call_once(once, [] {
        const std::string path = modulePath();
        void* handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
        if (!handle) {
            const char* e = dlerror();
            failure = "cannot load " + path + " (OpenImageIO): " + (e ? e : "unknown error");
            return;
        }
        using Entry = const Api* (*)();
        auto entry = reinterpret_cast<Entry>(dlsym(handle, "relume_oiio_module_api"));
        const Api* a = entry ? entry() : nullptr;
        if (!a || a->version != kApiVersion) {
            failure = path + " is not this build's OpenImageIO module (rebuild relume)";
            return;
        }
        loaded = a;  // never unloaded: OpenImageIO keeps global state until exit
    });
    if (!loaded) throw std::runtime_error(failure);
    return *loaded;
}

}  // namespace relume::oiio_module
