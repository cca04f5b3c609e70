// relume-view's frame stream over the ViewServer's player (frame_stream.h):
// the state messages parsed as frame requests, the passes of a state's frame.
#include <cmath>
#include <string>

#include <fmt/format.h>

#include "frame_stream.h"
#include "relume/core/image.h"
#include "relume/core/stopwatch.h"
#include "relume/player/playback.h"
#include "relume/view/view.h"

namespace relume {
namespace {

using nlohmann::json;

// The direct layer of a moving frame: one of each pixel's recorded samples,
// a different one each frame (CachePlayer::directPreview), so successive
// frames of a slow drag average towards the still frame's layer.
ImageRGB movingDirectLayer(const CachePlayer& player, const std::vector<PunctualLight>& lights,
                           uint64_t frameNumber) {
    return player.directPreview(lights, frameNumber);
}

ImageRGB layerOf(const Frame& frame, FrameRequest::Layer layer) {
    switch (layer) {
        case FrameRequest::Layer::Direct:
            return frame.direct;
        case FrameRequest::Layer::Indirect:
            return frame.indirect;
        default:
            return combinedImage(frame);
    }
}

// The pass's image encoded in the player's pool (tone mapping in parallel
// over rows): JPEG unless final, then lossless PNG.
StreamPass encodePass(const CachePlayer& player, const ImageRGB& image, float exposure, bool final,
                      int jpegQuality, json meta) {
    StreamPass out;
    const Stopwatch t;
    player.runInPool([&] {
        out.image = final ? encodePngPreview(image, exposure, 1)
                          : encodeJpeg(tonemapRows(image, exposure), image.width, image.height,
                                       jpegQuality);
    });
    meta["format"] = final ? "png" : "jpeg";
    meta["encodeMs"] = t.milliseconds();
    meta["width"] = image.width;
    meta["height"] = image.height;
    meta["final"] = final;
    out.meta = std::move(meta);
    return out;
}

json passMeta(const StreamState& state, uint64_t frameNumber, uint32_t pass, const char* kind,
              double ms, const Frame& frame) {
    return json{{"type", "frame"},
                {"seq", state.seq},
                {"frame", frameNumber},
                {"pass", pass},
                {"kind", kind},
                {"ms", ms},
                {"compact", frame.timing.compact},
                {"weightFraction", frame.progress.weightFraction},
                {"treesRead", frame.progress.treesRead},
                {"treesWeighted", frame.progress.treesWeighted},
                {"coverage", frame.coverage}};
}

}  // namespace

StreamState ViewServer::parseStreamState(const std::string& text) const {
    json body;
    try {
        body = json::parse(text);
    } catch (const json::exception& e) {
        throw RequestError(400, std::string("message: malformed JSON: ") + e.what());
    }
    if (!body.is_object()) throw RequestError(400, "message: expected a JSON object");
    StreamState s;
    for (const auto& item : body.items()) {
        const std::string& k = item.key();
        if (k != "seq" && k != "still" && k != "lights" && k != "exposure" && k != "layer")
            throw RequestError(400, "message: unknown field '" + k + "'");
    }
    if (body.contains("seq")) {
        const json& v = body["seq"];
        if (!v.is_number_unsigned() && !(v.is_number_integer() && v.get<int64_t>() >= 0))
            throw RequestError(400, "seq: expected an integer >= 0");
        s.seq = v.get<uint64_t>();
        body.erase("seq");
    }
    if (body.contains("still")) {
        if (!body["still"].is_boolean()) throw RequestError(400, "still: expected true or false");
        s.still = body["still"].get<bool>();
        body.erase("still");
    }
    body["mode"] = "view";  // the stream plays the cache; growth goes through the HTTP API
    s.request = parseFrameRequest(body.dump());
    return s;
}

void ViewServer::renderStreamPasses(const StreamState& state, uint64_t frameNumber, bool refine,
                                    const std::function<bool(StreamPass&&)>& emit) {
    const FrameRequest& r = state.request;
    const int quality = options_.jpegQuality;
    if (!refine) {
        // The moving frame: the direct layer's preview and the cache's
        // indirect (its compact part where it plays one).
        Frame f;
        const Stopwatch t;
        std::shared_ptr<CachePlayer> p;
        {
            std::unique_lock<std::mutex> lock = lockFrame();
            p = player();
            const std::vector<float> w = p->weights(r.lights);
            f.indirect = p->combine(w, &f.timing);
            if (p->compensates()) {
                const ImageRGB nearField = p->compensation(r.lights);
                for (size_t i = 0; i < f.indirect.pixels.size(); ++i)
                    f.indirect.pixels[i] += nearField.pixels[i];
            }
            f.direct = movingDirectLayer(*p, r.lights, frameNumber);
        }
        const double ms = t.milliseconds();
        emit(encodePass(*p, layerOf(f, r.layer), r.exposure, false, quality,
                        passMeta(state, frameNumber, 0, "moving", ms, f)));
        return;
    }
    // The still frame: the recorded direct samples with the cache's indirect
    // (final unless that indirect is the compact part's), then the exact
    // combine's progressive passes.
    std::unique_lock<std::mutex> lock = lockFrame();
    const std::shared_ptr<CachePlayer> p = player();
    const Stopwatch t;
    if (!p->playsCompact()) {
        Frame f = p->render(r.lights);
        lock.unlock();
        emit(encodePass(*p, layerOf(f, r.layer), r.exposure, true, quality,
                        passMeta(state, frameNumber, 1, "direct", t.milliseconds(), f)));
        return;
    }
    Frame f = p->render(r.lights);
    lock.unlock();
    if (!emit(encodePass(*p, layerOf(f, r.layer), r.exposure, false, quality,
                         passMeta(state, frameNumber, 1, "direct", t.milliseconds(), f))))
        return;
    lock.lock();
    ProgressiveOptions po;
    po.seed = frameNumber + 1;
    p->renderProgressive(r.lights, po, [&](const Frame& frame, const ProgressivePass& pass) {
        Frame shown;
        shown.direct = frame.direct;
        shown.indirect = frame.indirect;
        shown.coverage = frame.coverage;
        shown.timing = frame.timing;
        shown.timing.compact = false;
        shown.progress = pass;
        return emit(encodePass(
            *p, layerOf(shown, r.layer), r.exposure, pass.final, quality,
            passMeta(state, frameNumber, 2 + pass.index, "exact", 1e3 * pass.seconds, shown)));
    });
}

}  // namespace relume
