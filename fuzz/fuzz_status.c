/* libFuzzer: arbitrary bus bytes into the Dynamixel status parser. Every
 * packet it reports must be well formed and its verdict must match the
 * checksum; a good one must equal the packet the instruction builder makes
 * from the same fields (status and instruction packets share one layout). */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "dxl.h"

static void check(int ok)
{
    if (!ok)
        abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    hs_dxl_parser_t p;
    hs_dxl_parser_reset(&p);
    for (size_t i = 0; i < size; i++) {
        hs_dxl_result_t r = hs_dxl_parser_rx(&p, data[i]);
        if (r == HS_DXL_MORE)
            continue;
        uint8_t len = hs_dxl_status_len(&p);
        check(len >= 6 && len <= HS_DXL_STATUS_MAX && p.pkt[0] == 0xFF && p.pkt[1] == 0xFF);
        check(hs_dxl_status_id(&p) != 0xFF);
        uint8_t sum = 0;
        for (uint8_t k = 2; k < len; k++)
            sum = (uint8_t)(sum + p.pkt[k]);
        check((r == HS_DXL_STATUS_OK) == (sum == 0xFF));
        if (r == HS_DXL_STATUS_OK) {
            uint8_t again[HS_DXL_STATUS_MAX];
            uint8_t n = hs_dxl_instruction(again, sizeof again, hs_dxl_status_id(&p), hs_dxl_status_error(&p),
                                           hs_dxl_status_params(&p), hs_dxl_status_n_params(&p));
            check(n == len && !memcmp(again, p.pkt, len));
        }
    }
    return 0;
}
