// Exact voxel accumulation: per-voxel integer sums in r32ui images, resolved to float by a separate pass.
// Every fragment adds q = round(255 * value) * w per channel (8-bit quantised albedo, normal and emission
// relative to u_emission_scale; w = coverage weight 1..4), so sums are exact, order-independent, bit-identical
// between runs, and subtractable (a moving object's old contribution is removed with the same values).
// Overflow bound: a channel sums 255 * w per fragment in 32 bits, so one voxel may receive at most
// MAX_WEIGHT_PER_VOXEL = (2^32 - 1) / 255 = 16,843,009 units of weight (4,210,752 fully covered MSAA-4x
// fragments, or 16.8 M binary ones); the resolve pass flags a voxel past it and the host raises an error.
#define ACC_ALBEDO_R 0
#define ACC_ALBEDO_G 1
#define ACC_ALBEDO_B 2
#define ACC_NORMAL_X 3
#define ACC_NORMAL_Y 4
#define ACC_NORMAL_Z 5
#define ACC_WEIGHT 6
#define ACC_TWO_SIDED 7
#define ACC_EMISSION_R 8
#define ACC_EMISSION_G 9
#define ACC_EMISSION_B 10
#define MAX_WEIGHT_PER_VOXEL 16843009u

#ifndef ACC_CHANNELS
#define ACC_CHANNELS 8
#endif

#ifdef ACC_WRITE
#define ACC_QUALIFIER coherent
#else
#define ACC_QUALIFIER readonly
#endif
layout(r32ui, binding = 0) uniform ACC_QUALIFIER uimage3D u_acc[ACC_CHANNELS];
