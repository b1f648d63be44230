/*
 * thmb_status.c - names of the status codes (thmb_status.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include "thmb_status.h"

const char *thmb_status_name(int status)
{
    const char *name = "THMB_UNKNOWN";
    switch (status) {
    case (int)THMB_OK: name = "THMB_OK"; break;
    case (int)THMB_ERR_NULL: name = "THMB_ERR_NULL"; break;
    case (int)THMB_ERR_NONFINITE: name = "THMB_ERR_NONFINITE"; break;
    case (int)THMB_ERR_RANGE: name = "THMB_ERR_RANGE"; break;
    case (int)THMB_ERR_NOT_SPD: name = "THMB_ERR_NOT_SPD"; break;
    case (int)THMB_ERR_CFG_NONFINITE: name = "THMB_ERR_CFG_NONFINITE"; break;
    case (int)THMB_ERR_CFG_DT: name = "THMB_ERR_CFG_DT"; break;
    case (int)THMB_ERR_CFG_GAIN: name = "THMB_ERR_CFG_GAIN"; break;
    case (int)THMB_ERR_CFG_UNSTABLE: name = "THMB_ERR_CFG_UNSTABLE"; break;
    case (int)THMB_ERR_CFG_PARAM_RANGE: name = "THMB_ERR_CFG_PARAM_RANGE"; break;
    case (int)THMB_ERR_CFG_PARAM_EST: name = "THMB_ERR_CFG_PARAM_EST"; break;
    case (int)THMB_ERR_CFG_SENSOR: name = "THMB_ERR_CFG_SENSOR"; break;
    case (int)THMB_ERR_CFG_MARGIN: name = "THMB_ERR_CFG_MARGIN"; break;
    case (int)THMB_ERR_CFG_MODE: name = "THMB_ERR_CFG_MODE"; break;
    case (int)THMB_ERR_CFG_PERSIST: name = "THMB_ERR_CFG_PERSIST"; break;
    case (int)THMB_ERR_CFG_FIXED: name = "THMB_ERR_CFG_FIXED"; break;
    case (int)THMB_ERR_CFG_WINDOW: name = "THMB_ERR_CFG_WINDOW"; break;
    case (int)THMB_ERR_CFG_LIMITS: name = "THMB_ERR_CFG_LIMITS"; break;
    case (int)THMB_ERR_CFG_PAYLOAD: name = "THMB_ERR_CFG_PAYLOAD"; break;
    case (int)THMB_ERR_NOT_INIT: name = "THMB_ERR_NOT_INIT"; break;
    case (int)THMB_ERR_CYCLE_REPEAT: name = "THMB_ERR_CYCLE_REPEAT"; break;
    case (int)THMB_ERR_DESIRED: name = "THMB_ERR_DESIRED"; break;
    default: name = "THMB_UNKNOWN"; break;
    }
    return name;
}
