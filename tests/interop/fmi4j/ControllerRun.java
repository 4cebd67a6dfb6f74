// Runs controller-side FMUs (FMI 2.0) in FMI4j for tests/test_controller_fmus_fmi4j.py.
// Usage: java -cp CLASSPATH ControllerRun.java FMU SPEC OUT [FMU SPEC OUT ...]
//
// SPEC is a text file, one item per line, every double as the hex of its IEEE-754 bits (exact):
//   h HEX | steps N | snapshot M | real VR HEX | bool VR true|false | string VR TEXT (parameters, set in
//   initialisation mode) | inputs VR... | outputs VR... | row HEX... (the inputs of point k, N + 1 rows)
// At each point k = 0..N: write the inputs of k, read the outputs (a row of OUT), doStep(k h, h)
// if k < N. After the run, the FMU state taken at point M (before its inputs are written) is set
// back and points M..N are run again, then once more from a serialised and deserialised copy of
// that state; both must give the first run's rows bit for bit. OUT gets "row HEX..." lines, then
// "state OK" or "state MISMATCH at point k". Exit 0 unless an FMI call fails.
import java.io.File;
import java.io.PrintWriter;
import java.nio.file.Files;
import java.util.ArrayList;
import java.util.Arrays;
import java.util.List;

import no.ntnu.ihb.fmi4j.importer.fmi2.CoSimulationSlave;
import no.ntnu.ihb.fmi4j.importer.fmi2.Fmu;

public class ControllerRun {
    static double bits(String hex) { return Double.longBitsToDouble(Long.parseUnsignedLong(hex, 16)); }

    static long[] vrs(String[] f) {
        long[] out = new long[f.length - 1];
        for (int i = 1; i < f.length; i++) out[i - 1] = Long.parseLong(f[i]);
        return out;
    }

    static void check(boolean ok, CoSimulationSlave s, String what) {
        if (!ok) throw new IllegalStateException(what + " failed: " + s.getLastStatus());
    }

    static void checkStatus(no.ntnu.ihb.fmi4j.FmiStatus st, String what) {
        if (st != no.ntnu.ihb.fmi4j.FmiStatus.OK) throw new IllegalStateException(what + " returned " + st);
    }

    // points from..steps: write inputs, read outputs into rows[k], step
    static void run(CoSimulationSlave s, int from, int steps, double h, long[] in, long[] out, double[][] inputs,
                    double[][] rows) {
        for (int k = from; k <= steps; k++) {
            if (in.length > 0) checkStatus(s.writeReal(in, inputs[k]), "writeReal at point " + k);
            double[] row = new double[out.length];
            checkStatus(s.readReal(out, row), "readReal at point " + k);
            rows[k] = row;
            if (k < steps) check(s.doStep(k * h, h), s, "doStep at point " + k);
        }
    }

    static int firstDifference(double[][] a, double[][] b, int from) {
        for (int k = from; k < a.length; k++) {
            for (int i = 0; i < a[k].length; i++) {
                if (Double.doubleToRawLongBits(a[k][i]) != Double.doubleToRawLongBits(b[k][i])) return k;
            }
        }
        return -1;
    }

    static void one(String fmuPath, String specPath, String outPath) throws Exception {
        double h = 0;
        int steps = 0, snapshot = 0;
        long[] in = new long[0], out = new long[0];
        List<long[]> realVr = new ArrayList<>(), boolVr = new ArrayList<>();
        List<Double> realValue = new ArrayList<>();
        List<Boolean> boolValue = new ArrayList<>();
        List<long[]> stringVr = new ArrayList<>();
        List<String> stringValue = new ArrayList<>();
        List<double[]> rowsIn = new ArrayList<>();
        for (String line : Files.readAllLines(new File(specPath).toPath())) {
            String[] f = line.trim().split("\\s+");
            switch (f[0]) {
                case "h": h = bits(f[1]); break;
                case "steps": steps = Integer.parseInt(f[1]); break;
                case "snapshot": snapshot = Integer.parseInt(f[1]); break;
                case "real": realVr.add(new long[] {Long.parseLong(f[1])}); realValue.add(bits(f[2])); break;
                case "bool": boolVr.add(new long[] {Long.parseLong(f[1])}); boolValue.add(Boolean.parseBoolean(f[2])); break;
                case "string": stringVr.add(new long[] {Long.parseLong(f[1])}); stringValue.add(f[2]); break;
                case "inputs": in = vrs(f); break;
                case "outputs": out = vrs(f); break;
                case "row": {
                    double[] r = new double[f.length - 1];
                    for (int i = 1; i < f.length; i++) r[i - 1] = bits(f[i]);
                    rowsIn.add(r);
                    break;
                }
                default: throw new IllegalArgumentException(specPath + ": unknown line " + line);
            }
        }
        double[][] inputs = rowsIn.toArray(new double[0][]);
        if (inputs.length != steps + 1) throw new IllegalArgumentException(specPath + ": need steps + 1 input rows");
        Fmu fmu = Fmu.from(new File(fmuPath));
        CoSimulationSlave s = fmu.asCoSimulationFmu().newInstance();
        check(s.setupExperiment(0.0, 0.0, 0.0), s, "setupExperiment");
        check(s.enterInitializationMode(), s, "enterInitializationMode");
        for (int i = 0; i < realVr.size(); i++) {
            checkStatus(s.writeReal(realVr.get(i), new double[] {realValue.get(i)}), "writeReal parameter " + realVr.get(i)[0]);
        }
        // FMI4j 0.38 hands the JVM's boolean array (1 byte per value) to fmi2SetBoolean as an
        // fmi2Boolean array (an int per value), so the FMU reads 4 bytes for one value and a lone
        // false arrives as true whenever the bytes after it are not 0. Each value therefore goes
        // alone, followed by three false bytes: the int the FMU reads is exactly the value.
        for (int i = 0; i < boolVr.size(); i++) {
            boolean[] padded = {boolValue.get(i), false, false, false};
            checkStatus(s.writeBoolean(boolVr.get(i), padded), "writeBoolean parameter " + boolVr.get(i)[0]);
        }
        for (int i = 0; i < stringVr.size(); i++) {
            checkStatus(s.writeString(stringVr.get(i), new String[] {stringValue.get(i)}), "writeString parameter " + stringVr.get(i)[0]);
        }
        check(s.exitInitializationMode(), s, "exitInitializationMode");
        double[][] first = new double[steps + 1][];
        run(s, 0, snapshot - 1, h, in, out, inputs, first);  // points 0..snapshot-1, and the step into snapshot
        check(s.doStep((snapshot - 1) * h, h), s, "doStep into the snapshot point");
        long state = s.getFMUstate();
        check(state != 0, s, "getFMUstate");
        run(s, snapshot, steps, h, in, out, inputs, first);
        check(s.setFMUstate(state), s, "setFMUstate");
        double[][] again = first.clone();
        run(s, snapshot, steps, h, in, out, inputs, again);
        byte[] blob = s.serializeFMUstate(state);
        long restored = s.deSerializeFMUstate(blob);
        check(s.setFMUstate(restored), s, "setFMUstate (deserialised)");
        double[][] third = first.clone();
        run(s, snapshot, steps, h, in, out, inputs, third);
        s.freeFMUstate(state);
        s.freeFMUstate(restored);
        s.terminate();
        s.close();
        fmu.close();
        try (PrintWriter w = new PrintWriter(outPath)) {
            for (double[] row : first) {
                StringBuilder b = new StringBuilder("row");
                for (double v : row) b.append(' ').append(Long.toHexString(Double.doubleToRawLongBits(v)));
                w.println(b);
            }
            int d2 = firstDifference(first, again, snapshot), d3 = firstDifference(first, third, snapshot);
            w.println(d2 < 0 && d3 < 0 ? "state OK" : "state MISMATCH at point " + Math.max(d2, d3)
                      + " (set " + d2 + ", deserialised " + d3 + ")");
        }
    }

    public static void main(String[] args) throws Exception {
        for (int i = 0; i + 2 < args.length; i += 3) one(args[i], args[i + 1], args[i + 2]);
        System.out.println("done " + Arrays.toString(args).length());
    }
}
