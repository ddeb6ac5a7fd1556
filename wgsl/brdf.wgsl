// Cook-Torrance specular (GGX D, height-correlated Smith V, Schlick F) and the ACES tone map
// (docs/design.md, "Lighting").

const PI: f32 = 3.14159265358979;
const MIN_ROUGHNESS: f32 = 0.045;  // D_GGX is singular at roughness 0 (the reference renderer does not clamp)

fn d_ggx(n_dot_h: f32, a: f32) -> f32 {
    let a2 = a * a;
    let d = n_dot_h * n_dot_h * (a2 - 1.0) + 1.0;
    return a2 / (PI * d * d);
}

// Heitz 2014, with G / (4 N.V N.L) folded in.
fn v_smith_ggx_correlated(n_dot_v: f32, n_dot_l: f32, a: f32) -> f32 {
    let a2 = a * a;
    let gv = n_dot_l * sqrt(n_dot_v * n_dot_v * (1.0 - a2) + a2);
    let gl = n_dot_v * sqrt(n_dot_l * n_dot_l * (1.0 - a2) + a2);
    return 0.5 / max(gv + gl, 1e-4);
}

fn f_schlick(f0: vec3f, v_dot_h: f32) -> vec3f {
    return f0 + (vec3f(1.0) - f0) * pow(1.0 - v_dot_h, 5.0);
}

// Radiance reflected toward V from one directional light of unit irradiance along L (times N.L).
fn cook_torrance(n: vec3f, v: vec3f, l: vec3f, diffuse_color: vec3f, f0: vec3f, roughness: f32) -> vec3f {
    let n_dot_l = max(dot(n, l), 0.0);
    let n_dot_v = max(dot(n, v), 1e-4);
    let h = normalize(v + l);
    let n_dot_h = max(dot(n, h), 0.0);
    let v_dot_h = clamp(dot(v, h), 0.0, 1.0);  // rounding can put v.h a ulp above 1: pow(negative, 5) is NaN
    let r = max(roughness, MIN_ROUGHNESS);
    let a = r * r;
    let f = f_schlick(f0, v_dot_h);
    let specular = d_ggx(n_dot_h, a) * v_smith_ggx_correlated(n_dot_v, n_dot_l, a) * f;
    let diffuse = (vec3f(1.0) - f) * diffuse_color / PI;
    return (diffuse + specular) * n_dot_l;
}

// ACES filmic fit (Narkowicz 2015).
fn aces(radiance: vec3f) -> vec3f {
    // Beyond 1e4 the curve is flat at 1; the bound keeps x * x finite (inf / inf would be NaN, a black pixel).
    let x = min(radiance, vec3f(1e4));
    return clamp((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), vec3f(0.0), vec3f(1.0));
}
