/*
 * thmb_sizeof.c - sizes of the public structures, for bindings that mirror them (host/thmb_host/_clib.py).
 * Part of the core so that every build (host, target) reports the layout it really has.
 *
 * SPDX-License-Identifier: MIT
 */
#include <stddef.h>

#include "thmb.h"

size_t thmb_sizeof(int which);

/** Size of a public type: 0 config, 1 input, 2 output, 3 diag, 4 trig, 5 thmb_t, 6 thmb_cfg_report_t,
 * 7 thmb_box_spec_t; the robot's sizes the layouts depend on: 8 THMB_NJ, 9 THMB_NP, 10 THMB_NX, 11 THMB_NTRIG
 * (thmb_robot_name() gives its name); 0 for other values. */
size_t thmb_sizeof(int which)
{
    size_t n = 0U;
    switch (which) {
    case 0: n = sizeof(thmb_config_t); break;
    case 1: n = sizeof(thmb_input_t); break;
    case 2: n = sizeof(thmb_output_t); break;
    case 3: n = sizeof(thmb_diag_t); break;
    case 4: n = sizeof(thmb_trig_t); break;
    case 5: n = sizeof(thmb_t); break;
    case 6: n = sizeof(thmb_cfg_report_t); break;
    case 7: n = sizeof(thmb_box_spec_t); break;
    case 8: n = (size_t)THMB_NJ; break;
    case 9: n = (size_t)THMB_NP; break;
    case 10: n = (size_t)THMB_NX; break;
    case 11: n = (size_t)THMB_NTRIG; break;
    default: n = 0U; break;
    }
    return n;
}
