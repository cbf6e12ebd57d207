/*
 * sx1278_regs.h - Semtech SX1276/77/78 register map, LoRa mode only.
 *
 * Every register and bit-field the driver or the simavr chip model touches is named
 * here, with its reset value where it matters; logic never uses a bare number.
 * Addresses and fields from the SX1276/77/78/79 datasheet (rev. 7), section 6.4.
 */
#ifndef SX1278_REGS_H
#define SX1278_REGS_H

/* ---- SPI framing ------------------------------------------------------- */
#define SX_SPI_WRITE            0x80u   /* wnr bit: set for a write access */
#define SX_SPI_ADDR_MASK        0x7Fu   /* 7-bit register address */

/* ---- Register addresses (LoRa page) ----------------------------------- */
#define SX_REG_FIFO                 0x00u /* FIFO read/write access at RegFifoAddrPtr */
#define SX_REG_OP_MODE              0x01u /* LongRangeMode, LowFrequencyModeOn, Mode */
#define SX_REG_FRF_MSB              0x06u /* carrier frequency, bits 23..16 */
#define SX_REG_FRF_MID              0x07u /* carrier frequency, bits 15..8 */
#define SX_REG_FRF_LSB              0x08u /* carrier frequency, bits 7..0 */
#define SX_REG_PA_CONFIG            0x09u /* PA selection and output power */
#define SX_REG_OCP                  0x0Bu /* over-current protection */
#define SX_REG_LNA                  0x0Cu /* LNA gain */
#define SX_REG_FIFO_ADDR_PTR        0x0Du /* SPI pointer into the 256-byte FIFO */
#define SX_REG_FIFO_TX_BASE_ADDR    0x0Eu /* where TX payloads start */
#define SX_REG_FIFO_RX_BASE_ADDR    0x0Fu /* where RX payloads are written */
#define SX_REG_FIFO_RX_CURRENT_ADDR 0x10u /* start of the last received packet */
#define SX_REG_IRQ_FLAGS_MASK       0x11u /* 1 masks the IRQ */
#define SX_REG_IRQ_FLAGS            0x12u /* IRQ flags, write 1 to clear */
#define SX_REG_RX_NB_BYTES          0x13u /* payload length of the last packet */
#define SX_REG_PKT_SNR_VALUE        0x19u /* SNR of last packet, two's complement, 0.25 dB */
#define SX_REG_PKT_RSSI_VALUE       0x1Au /* RSSI of last packet, offset by -164 (LF port) */
#define SX_REG_RSSI_VALUE           0x1Bu /* current RSSI */
#define SX_REG_HOP_CHANNEL          0x1Cu /* CrcOnPayload of the last header */
#define SX_REG_MODEM_CONFIG1        0x1Du /* Bw, CodingRate, ImplicitHeaderModeOn */
#define SX_REG_MODEM_CONFIG2        0x1Eu /* SpreadingFactor, RxPayloadCrcOn, SymbTimeout(9:8) */
#define SX_REG_SYMB_TIMEOUT_LSB     0x1Fu /* RX single timeout, bits 7..0 */
#define SX_REG_PREAMBLE_MSB         0x20u /* preamble length, bits 15..8 */
#define SX_REG_PREAMBLE_LSB         0x21u /* preamble length, bits 7..0 */
#define SX_REG_PAYLOAD_LENGTH       0x22u /* TX payload length (explicit header: bytes to send) */
#define SX_REG_MAX_PAYLOAD_LENGTH   0x23u /* RX: longer packets are dropped */
#define SX_REG_MODEM_CONFIG3        0x26u /* LowDataRateOptimize, AgcAutoOn */
#define SX_REG_DETECT_OPTIMIZE      0x31u /* LoRa detection optimize */
#define SX_REG_DETECTION_THRESHOLD  0x37u /* LoRa detection threshold */
#define SX_REG_SYNC_WORD            0x39u /* LoRa sync word */
#define SX_REG_DIO_MAPPING1         0x40u /* DIO0..DIO3 function */
#define SX_REG_VERSION              0x42u /* silicon version */
#define SX_REG_PA_DAC               0x4Du /* high-power PA_BOOST (+20 dBm) switch */
#define SX_REG_COUNT                0x80u /* size of the register address space */

/* ---- RegOpMode (0x01) -------------------------------------------------- */
#define SX_OPMODE_LONG_RANGE        0x80u /* bit 7: 1 = LoRa (only writable in SLEEP) */
#define SX_OPMODE_LOW_FREQ_ON       0x08u /* bit 3: access LF registers (433 MHz band) */
#define SX_OPMODE_MODE_MASK         0x07u /* bits 2..0: transceiver mode */
#define SX_MODE_SLEEP               0x00u
#define SX_MODE_STDBY               0x01u
#define SX_MODE_FSTX                0x02u
#define SX_MODE_TX                  0x03u
#define SX_MODE_FSRX                0x04u
#define SX_MODE_RX_CONTINUOUS       0x05u
#define SX_MODE_RX_SINGLE           0x06u
#define SX_MODE_CAD                 0x07u

/* ---- Frequency synthesiser --------------------------------------------- */
#define SX_FXOSC_HZ                 32000000ul /* crystal */
#define SX_FRF_SHIFT                19u        /* Frf = f * 2^19 / FXOSC */
#define SX_FRF_DEFAULT              0x6C8000ul /* reset value: 434 MHz */

/* ---- RegPaConfig (0x09) ------------------------------------------------- */
#define SX_PA_SELECT_BOOST          0x80u /* bit 7: PA_BOOST pin (the Ra-02 is wired to it) */
#define SX_PA_MAX_POWER_SHIFT       4u    /* bits 6..4: Pmax = 10.8 + 0.6 * MaxPower (RFO only) */
#define SX_PA_MAX_POWER_MASK        0x70u
#define SX_PA_OUTPUT_POWER_MASK     0x0Fu /* bits 3..0: PA_BOOST Pout = 17 - (15 - OutputPower) */
#define SX_PA_BOOST_MIN_DBM         2
#define SX_PA_BOOST_MAX_DBM         17    /* without RegPaDac high-power mode */

/* ---- RegOcp (0x0B) ----------------------------------------------------- */
#define SX_OCP_ON                   0x20u /* bit 5 */
#define SX_OCP_TRIM_MASK            0x1Fu /* Imax = 45 + 5 * OcpTrim mA for trim <= 15 */
#define SX_OCP_TRIM_100MA           0x0Bu /* reset value: 100 mA */

/* ---- RegLna (0x0C) ----------------------------------------------------- */
#define SX_LNA_GAIN_SHIFT           5u    /* bits 7..5 */
#define SX_LNA_GAIN_G1              0x20u /* maximum gain (used with AGC off only) */
#define SX_LNA_BOOST_HF_MASK        0x03u /* HF port only; keep 00 at 433 MHz */

/* ---- RegIrqFlags (0x12) / RegIrqFlagsMask (0x11) ------------------------ */
#define SX_IRQ_RX_TIMEOUT           0x80u
#define SX_IRQ_RX_DONE              0x40u
#define SX_IRQ_PAYLOAD_CRC_ERROR    0x20u
#define SX_IRQ_VALID_HEADER         0x10u
#define SX_IRQ_TX_DONE              0x08u
#define SX_IRQ_CAD_DONE             0x04u
#define SX_IRQ_FHSS_CHANGE_CHANNEL  0x02u
#define SX_IRQ_CAD_DETECTED         0x01u
#define SX_IRQ_ALL                  0xFFu

/* ---- RegHopChannel (0x1C) ---------------------------------------------- */
#define SX_HOP_CRC_ON_PAYLOAD       0x40u /* bit 6: last header announced a payload CRC */

/* ---- RegModemConfig1 (0x1D) -------------------------------------------- */
#define SX_MC1_BW_SHIFT             4u    /* bits 7..4: signal bandwidth */
#define SX_MC1_BW_MASK              0xF0u
#define SX_BW_7K8                   0x0u
#define SX_BW_10K4                  0x1u
#define SX_BW_15K6                  0x2u
#define SX_BW_20K8                  0x3u
#define SX_BW_31K25                 0x4u
#define SX_BW_41K7                  0x5u
#define SX_BW_62K5                  0x6u
#define SX_BW_125K                  0x7u
#define SX_BW_250K                  0x8u
#define SX_BW_500K                  0x9u
#define SX_MC1_CR_SHIFT             1u    /* bits 3..1: coding rate 4/(4+CR), CR = 1..4 */
#define SX_MC1_CR_MASK              0x0Eu
#define SX_MC1_IMPLICIT_HEADER      0x01u /* bit 0: implicit header mode */

/* ---- RegModemConfig2 (0x1E) -------------------------------------------- */
#define SX_MC2_SF_SHIFT             4u    /* bits 7..4: spreading factor 6..12 */
#define SX_MC2_SF_MASK              0xF0u
#define SX_MC2_TX_CONTINUOUS        0x08u /* bit 3: continuous TX (test mode) */
#define SX_MC2_RX_PAYLOAD_CRC_ON    0x04u /* bit 2: add / check payload CRC */
#define SX_MC2_SYMB_TIMEOUT_MSB_MASK 0x03u /* bits 1..0: SymbTimeout(9:8) */

/* ---- RegModemConfig3 (0x26) -------------------------------------------- */
#define SX_MC3_LOW_DATA_RATE_OPT    0x08u /* bit 3: mandatory when Tsym > 16 ms */
#define SX_MC3_AGC_AUTO_ON          0x04u /* bit 2: LNA gain set by the AGC */

/* ---- RegDetectOptimize (0x31) / RegDetectionThreshold (0x37) ------------ */
#define SX_DETECT_OPTIMIZE_SF7_12   0xC3u /* reset value, SF7..SF12 */
#define SX_DETECTION_THRESH_SF7_12  0x0Au /* SF7..SF12 */

/* ---- RegDioMapping1 (0x40) --------------------------------------------- */
#define SX_DIO0_SHIFT               6u    /* bits 7..6 */
#define SX_DIO0_MASK                0xC0u
#define SX_DIO0_RX_DONE             0x00u /* 00: RxDone */
#define SX_DIO0_TX_DONE             0x40u /* 01: TxDone */
#define SX_DIO0_CAD_DONE            0x80u /* 10: CadDone */

/* ---- RegVersion (0x42) ------------------------------------------------- */
#define SX_VERSION_SX1278           0x12u

/* ---- RegPaDac (0x4D) --------------------------------------------------- */
#define SX_PA_DAC_DEFAULT           0x84u /* normal PA_BOOST, up to +17 dBm */
#define SX_PA_DAC_20DBM             0x87u /* +20 dBm on PA_BOOST */

/* ---- Packet RSSI (LF port, 433 MHz band) -------------------------------- */
#define SX_RSSI_OFFSET_LF_DBM       (-164) /* RSSI = -164 + PktRssiValue (+ SNR when SNR < 0) */
#define SX_FIFO_SIZE                256u

#endif /* SX1278_REGS_H */
