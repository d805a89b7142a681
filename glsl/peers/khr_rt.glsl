// The payload the driver ray-tracing peer's shaders hand back to its ray-generation shader: the
// same record as a HITS entry.
struct RtHit {
    float t;
    uint id;
    float u;
    float v;
};
