/* SPDX-License-Identifier: GPL-3.0-or-later */
/* status.c -- the English text of every mr_status, for error messages. */
#include "marey.h"

const char *mr_status_str(mr_status st)
{
    switch (st) {
    case MR_OK: return "no error";
    case MR_ERR_ARG: return "invalid argument";
    case MR_ERR_NONFINITE: return "input contains NaN or infinity";
    case MR_ERR_ZERO: return "zero-length vector, quaternion or bone";
    case MR_ERR_NOT_UNIT: return "quaternion or axis is not of unit length";
    case MR_ERR_NOT_ROTATION:
        return "matrix is not a rotation (not orthonormal, or a reflection)";
    case MR_ERR_SINGULAR: return "singular system";
    case MR_ERR_RANGE: return "value out of range";
    case MR_ERR_TOPOLOGY: return "parents must come before their children";
    case MR_ERR_NOMEM: return "out of memory";
    case MR_ERR_PARSE: return "malformed file";
    case MR_STATUS_COUNT: break;
    }
    return "unknown status";
}
