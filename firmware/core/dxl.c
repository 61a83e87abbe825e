#include "dxl.h"

static uint8_t checksum(const uint8_t *pkt, uint8_t total)
{
    uint8_t sum = 0;
    for (uint8_t i = 2; i < total - 1u; i++)
        sum = (uint8_t)(sum + pkt[i]);
    return (uint8_t)~sum;
}

uint8_t hs_dxl_instruction(uint8_t *out, uint8_t max, uint8_t id, uint8_t ins,
                           const uint8_t *params, uint8_t n)
{
    uint16_t total = (uint16_t)n + HS_DXL_OVERHEAD;
    if (total > max)
        return 0;
    out[0] = 0xFF;
    out[1] = 0xFF;
    out[2] = id;
    out[3] = (uint8_t)(n + 2u);
    out[4] = ins;
    for (uint8_t i = 0; i < n; i++)
        out[5 + i] = params[i];
    out[total - 1] = checksum(out, (uint8_t)total);
    return (uint8_t)total;
}

uint8_t hs_dxl_ping(uint8_t *out, uint8_t max, uint8_t id)
{
    return hs_dxl_instruction(out, max, id, HS_DXL_PING, 0, 0);
}

uint8_t hs_dxl_read(uint8_t *out, uint8_t max, uint8_t id, uint8_t addr, uint8_t len)
{
    uint8_t p[2] = {addr, len};
    return hs_dxl_instruction(out, max, id, HS_DXL_READ, p, 2);
}

uint8_t hs_dxl_write(uint8_t *out, uint8_t max, uint8_t id, uint8_t addr,
                     const uint8_t *data, uint8_t n)
{
    if ((uint16_t)n + 1u + HS_DXL_OVERHEAD > max)
        return 0;
    uint8_t total = (uint8_t)(n + 1u + HS_DXL_OVERHEAD);
    out[0] = 0xFF;
    out[1] = 0xFF;
    out[2] = id;
    out[3] = (uint8_t)(n + 3u);
    out[4] = HS_DXL_WRITE;
    out[5] = addr;
    for (uint8_t i = 0; i < n; i++)
        out[6 + i] = data[i];
    out[total - 1] = checksum(out, total);
    return total;
}

void hs_dxl_sync_begin(hs_dxl_sync_t *s, uint8_t *out, uint8_t max, uint8_t addr, uint8_t data_len)
{
    s->out = out;
    s->max = max;
    s->data_len = data_len;
    s->overflow = max < 8;
    s->pos = 7;
    if (s->overflow)
        return;
    hs_dxl_sync_header(out, 0, addr, data_len); /* len is set by hs_dxl_sync_end */
}

void hs_dxl_sync_add(hs_dxl_sync_t *s, uint8_t id, const uint8_t *data)
{
    if (s->overflow || (uint16_t)s->pos + s->data_len + 2u > s->max) {
        s->overflow = true;
        return;
    }
    s->out[s->pos++] = id;
    for (uint8_t i = 0; i < s->data_len; i++)
        s->out[s->pos++] = data[i];
}

uint8_t hs_dxl_sync_end(hs_dxl_sync_t *s)
{
    if (s->overflow || s->pos == 7)
        return 0;
    uint8_t total = (uint8_t)(s->pos + 1u);
    s->out[3] = (uint8_t)(total - 4u);
    s->out[total - 1] = checksum(s->out, total);
    return total;
}

void hs_dxl_parser_reset(hs_dxl_parser_t *p)
{
    p->pos = 0;
    p->sum = 0;
}

/* Restart the search for FF FF; a 0xFF that broke a packet may begin the next. */
static hs_dxl_result_t resync(hs_dxl_parser_t *p, uint8_t byte)
{
    p->pos = byte == 0xFF ? 1 : 0;
    return HS_DXL_MORE;
}

hs_dxl_result_t hs_dxl_parser_rx(hs_dxl_parser_t *p, uint8_t byte)
{
    switch (p->pos) {
    case 0:
    case 1:
        if (byte != 0xFF)
            return resync(p, byte);
        p->pkt[p->pos++] = 0xFF;
        return HS_DXL_MORE;
    case 2:
        if (byte == 0xFF) /* longer preamble; 0xFF is no valid id */
            return HS_DXL_MORE;
        p->pkt[2] = byte;
        p->sum = byte;
        p->pos = 3;
        return HS_DXL_MORE;
    case 3:
        if (byte < 2 || byte > HS_DXL_STATUS_MAX - 4u)
            return resync(p, byte);
        p->pkt[3] = byte;
        p->sum = (uint8_t)(p->sum + byte);
        p->pos = 4;
        return HS_DXL_MORE;
    default:
        p->pkt[p->pos++] = byte;
        if (p->pos < p->pkt[3] + 4u) {
            p->sum = (uint8_t)(p->sum + byte);
            return HS_DXL_MORE;
        }
        p->pos = 0;
        /* chk == ~sum exactly when sum + chk == 0xFF */
        return (uint8_t)(p->sum + byte) == 0xFF ? HS_DXL_STATUS_OK : HS_DXL_STATUS_BAD_CHECKSUM;
    }
}
