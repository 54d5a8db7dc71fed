/* The runtime's C API (tprobe/runtime/tprobe_rt.h): load a .nvdb or .tpatlas exported by
 * `tprobe export` and print the irradiance at a point, as sample_volume.cpp does. Build:
 * cc -std=c99 -I include sample_volume_c.c -ltprobe_rt.
 *   sample_volume_c VOLUME X Y Z [NX NY NZ] */
#include <tprobe/runtime/tprobe_rt.h>

#include <stdio.h>
#include <stdlib.h>

int main(int argc, char** argv) {
    tprobe_rt_volume* vol = NULL;
    tprobe_rt_status s;
    float p[3], n[3] = {0.0f, 1.0f, 0.0f}, rgb[3];
    if (argc < 5) {
        fprintf(stderr, "usage: sample_volume_c VOLUME X Y Z [NX NY NZ]\n");
        return 2;
    }
    s = tprobe_rt_load(argv[1], &vol);
    if (s != TPROBE_RT_OK) {
        fprintf(stderr, "sample_volume_c: %s: %s\n", argv[1], tprobe_rt_status_text(s));
        return 1;
    }
    p[0] = (float)atof(argv[2]), p[1] = (float)atof(argv[3]), p[2] = (float)atof(argv[4]);
    if (argc > 7) n[0] = (float)atof(argv[5]), n[1] = (float)atof(argv[6]), n[2] = (float)atof(argv[7]);
    if (!tprobe_rt_sample(vol, p, n, NULL, rgb)) {
        printf("no valid probe around the point\n");
    } else {
        printf("%u probes, spacing %g; irradiance %g %g %g W m^-2\n", tprobe_rt_probe_count(vol), tprobe_rt_level_spacing(vol, 0), rgb[0],
               rgb[1], rgb[2]);
    }
    tprobe_rt_free(vol);
    return 0;
}
