// librelume_oiio.so: relume's uses of OpenImageIO (oiio_module.h says why
// they live in a module of their own).
#include "oiio_module.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/imageio.h>

namespace relume::oiio_module {
namespace {

std::string encodePng(const unsigned char* rgb8, int width, int height, int zlibLevel,
                      std::vector<unsigned char>& png) {
    OIIO::ImageSpec spec(width, height, 3, OIIO::TypeDesc::UINT8);
    spec.attribute("png:compressionLevel", zlibLevel);
    OIIO::Filesystem::IOVecOutput proxy(png);
    auto out = OIIO::ImageOutput::create("png");
    if (!out || !out->supports("ioproxy"))
        return "OpenImageIO cannot write PNG to memory: " + OIIO::geterror();
    out->set_ioproxy(&proxy);
    if (!out->open("frame.png", spec) || !out->write_image(OIIO::TypeDesc::UINT8, rgb8) ||
        !out->close())
        return "cannot encode PNG: " + out->geterror();
    return "";
}

std::string renderPng(unsigned char* rgb8, int width, int height, const std::vector<Label>& labels,
                      const std::string& font, bool& labelled, std::vector<unsigned char>& png) {
    OIIO::ImageSpec spec(width, height, 3, OIIO::TypeDesc::UINT8);
    labelled = labels.empty();
    if (!labels.empty() && !font.empty()) {
        OIIO::ImageBuf buf(spec, rgb8);  // wraps rgb8: text lands in place
        labelled = true;
        for (const Label& l : labels)
            labelled &=
                OIIO::ImageBufAlgo::render_text(buf, l.x, l.y, l.text, l.size, font, l.colour);
    }
    // Into memory, not by name (a planted link at the name would be followed).
    OIIO::Filesystem::IOVecOutput proxy(png);
    auto out = OIIO::ImageOutput::create("png");
    if (!out || !out->supports("ioproxy")) return "cannot create a PNG writer: " + OIIO::geterror();
    out->set_ioproxy(&proxy);
    if (!out->open("preview.png", spec) || !out->write_image(OIIO::TypeDesc::UINT8, rgb8) ||
        !out->close())
        return "cannot write PNG: " + out->geterror();
    return "";
}

std::string decode(const unsigned char* bytes, size_t size, const char* formatName,
                   const std::function<std::string(int, int, int)>& check, DecodedImage& out) {
    OIIO::Filesystem::IOMemReader reader(bytes, size);
    auto input = OIIO::ImageInput::open(formatName, nullptr, &reader);
    if (!input) return "cannot decode: " + OIIO::geterror();
    const OIIO::ImageSpec& spec = input->spec();
    if (std::string refused = check(spec.width, spec.height, spec.nchannels); !refused.empty())
        return refused;
    out.width = spec.width, out.height = spec.height, out.channels = spec.nchannels;
    out.pixels.assign(static_cast<size_t>(spec.width) * static_cast<size_t>(spec.height) *
                          static_cast<size_t>(spec.nchannels),
                      0.0f);
    if (!input->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, out.pixels.data()))
        return "cannot decode: " + input->geterror();
    input->close();
    return "";
}

const Api kApi{kApiVersion, encodePng, renderPng, decode};

}  // namespace
}  // namespace relume::oiio_module

extern "C" __attribute__((visibility("default"))) const relume::oiio_module::Api*
relume_oiio_module_api() {
    return &relume::oiio_module::kApi;
}
