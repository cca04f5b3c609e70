// relume-view's frame stream over the ViewServer's player (frame_stream.h):
// the state messages parsed as frame requests, the passes of a state's frame.
#include <algorithm>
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

// `directSamples`: the camera samples per pixel in the pass's direct layer.
json passMeta(const StreamState& state, uint64_t frameNumber, uint32_t pass, const char* kind,
              double ms, const Frame& frame, uint32_t directSamples) {
    return json{{"type", "frame"},
                {"seq", state.seq},
                {"frame", frameNumber},
                {"pass", pass},
                {"kind", kind},
                {"ms", ms},
                {"directSamples", directSamples},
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
        if (k != "seq" && k != "still" && k != "lights" && k != "exposure" && k != "layer" &&
            k != "camera")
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
        // The moving frame: the direct layer's preview (one sample a pixel, a
        // different one each frame) and the cache's indirect (its compact
        // part where it plays one).
        // With a budget (ViewOptions::movingBudgetMs) at the resolution
        // factor the last moving frame chose.
        // A surface cache's: one camera sample a pixel.
        Frame f;
        const Stopwatch t;
        std::shared_ptr<CachePlayer> p;
        const int factor = options_.movingBudgetMs > 0 ? movingFactor_.load() : 1;
        {
            std::unique_lock<std::mutex> lock = lockFrame();
            p = player();
            f = surface_ ? renderSurface(r, 1, factor)
                         : p->renderPreview(r.lights, frameNumber, factor);
        }
        const double ms = t.milliseconds();
        json meta = passMeta(state, frameNumber, 0, "moving", ms, f, 1);
        meta["scale"] = factor;
        StreamPass out =
            encodePass(*p, layerOf(f, r.layer), r.exposure, false, quality, std::move(meta));
        if (options_.movingBudgetMs > 0) {
            const double spent = ms + out.meta["encodeMs"].get<double>();
            if (spent > options_.movingBudgetMs && factor < 4)
                movingFactor_.store(factor * 2);
            // Finer only where the finer frame (4× the pixels) would keep
            // to three quarters of the budget: no frame over it each time
            // the factor comes back.
            else if (4 * spent < 0.75 * options_.movingBudgetMs && factor > 1)
                movingFactor_.store(factor / 2);
        }
        emit(std::move(out));
        return;
    }
    // The still frame: the direct layer refined (2 samples a pixel, then
    // twice as many each pass, until every recorded sample) with the cache's
    // indirect (final when that is the exact combine's and every sample is
    // in), then, where the indirect was the compact part's, the exact
    // combine's progressive passes.
    std::unique_lock<std::mutex> lock = lockFrame();
    const std::shared_ptr<CachePlayer> p = player();
    if (surface_) {
        // A surface cache's still frame is one pass: every camera sample.
        const int spp = surfaceSamples(r);
        const Stopwatch t;
        const Frame f = renderSurface(r, spp);
        lock.unlock();
        emit(encodePass(*p, layerOf(f, r.layer), r.exposure, true, quality,
                        passMeta(state, frameNumber, 1, "direct", t.milliseconds(), f,
                                 static_cast<uint32_t>(spp))));
        return;
    }
    CachePlayer::DirectRefinement refinement;
    uint32_t passNumber = 1;
    for (uint32_t count = std::min(2u, p->directSamplesPerPixel());; count = refinement.samples) {
        const Stopwatch t;
        const Frame f = p->renderRefined(r.lights, count, refinement);
        lock.unlock();
        const bool final = refinement.final() && !p->playsCompact();
        if (!emit(encodePass(*p, layerOf(f, r.layer), r.exposure, final, quality,
                             passMeta(state, frameNumber, passNumber++, "direct", t.milliseconds(),
                                      f, refinement.samples))) ||
            final)
            return;
        lock.lock();
        if (refinement.final()) break;
    }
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
        return emit(encodePass(*p, layerOf(shown, r.layer), r.exposure, pass.final, quality,
                               passMeta(state, frameNumber, passNumber + pass.index, "exact",
                                        1e3 * pass.seconds, shown, p->directSamplesPerPixel())));
    });
}

}  // namespace relume
