package ejcosim;

import java.io.BufferedWriter;
import java.io.File;
import java.io.IOException;
import java.nio.charset.StandardCharsets;
import java.nio.file.Files;
import java.nio.file.Path;
import java.util.ArrayList;
import java.util.LinkedHashMap;
import java.util.List;
import java.util.Map;

import no.ntnu.ihb.fmi4j.importer.fmi2.CoSimulationSlave;
import no.ntnu.ihb.fmi4j.importer.fmi2.Fmu;

/**
 * A fixed-step co-simulation master on FMI4j (info.laht.fmi4j:fmi-import): the same algorithms as
 * ejcosim's fmpy master (python/ejcosim/master/), so that the FMUs' results can be compared bit
 * for bit across importers.
 *
 * <p>Usage: {@code java -cp fmi4j-master.jar:lib/* ejcosim.Fmi4jMaster CONFIG...}: one run per
 * CONFIG, in turn, each with its own FMU instances (one JVM for several runs: its start is most of
 * a short run's cost). CONFIG is a text file, one directive per line (written by
 * tests/test_importers.py from an SSP archive):
 * <pre>
 *   fmu NAME PATH                    a component (the order of these lines is the step order)
 *   set NAME VAR Real|Integer|Boolean VALUE   a parameter, set before fmi2SetupExperiment
 *   connect SRC SVAR DST DVAR        a Real connection (output to input)
 *   record NAME VAR                  a Real variable recorded at every communication point
 *   start T0 | step H | steps N      start time (s), communication step (s), number of steps
 *   algorithm jacobi|gauss-seidel    Jacobi: all inputs from the outputs at t, then all step;
 *                                    Gauss-Seidel: in order, each takes its inputs just before its step
 *   clock float|ns|accumulated       t0 + k h (step h); integer ns (step t_{k+1} - t_k); t += h (step h)
 *   out PATH                         the result: CSV, the header then every value as a Java hex double
 * </pre>
 * Initialisation: every FMU is instantiated, its parameters set, fmi2SetupExperiment(t0, no stop
 * time) and fmi2EnterInitializationMode; the initial values are propagated (outputs to inputs,
 * in order, twice) and fmi2ExitInitializationMode called. No stop time is passed because FMI4j's
 * doStep refuses a step whose end t + h exceeds it, which the accumulated clock does by 2e-13 s.
 */
public final class Fmi4jMaster {

    /** One component: the FMU, its instance and its input wiring. */
    private static final class Comp {
        final String name;            // component name
        final Fmu fmu;                // the loaded FMU (owns the unpacked files)
        final CoSimulationSlave slave; // the instance
        final List<long[]> srcVr = new ArrayList<>();   // per source: its output value references
        final List<Comp> src = new ArrayList<>();       // per source: the source component
        final List<long[]> dstVr = new ArrayList<>();   // per source: this component's input value references

        Comp(String name, String path) throws IOException {
            this.name = name;
            this.fmu = Fmu.from(new File(path));
            this.slave = fmu.asCoSimulationFmu().newInstance(name);
        }

        long vr(String var) {
            return slave.getModelVariables().getValueReference(var);
        }

        /** Inputs from the current outputs of the sources (one read per source). */
        void transfer() {
            for (int i = 0; i < src.size(); i++) {
                double[] v = new double[srcVr.get(i).length];
                check(src.get(i).slave.readReal(srcVr.get(i), v).isOK(), src.get(i), "fmi2GetReal");
                check(slave.writeReal(dstVr.get(i), v).isOK(), this, "fmi2SetReal");
            }
        }
    }

    private static void check(boolean ok, Comp c, String call) {
        if (!ok) throw new IllegalStateException(c.name + ": " + call + " failed (" + c.slave.getLastStatus() + ")");
    }

    private static void set(Comp c, String var, String type, String value) {
        long[] vr = {c.vr(var)};
        boolean ok;
        switch (type) {
            case "Real": ok = c.slave.writeReal(vr, new double[] {Double.parseDouble(value)}).isOK(); break;
            case "Integer": ok = c.slave.writeInteger(vr, new int[] {Integer.parseInt(value)}).isOK(); break;
            case "Boolean":
                // FMI4j 0.38.0's JNI setBoolean passes the Java boolean[] (1 byte each) as fmi2Boolean* (int,
                // 4 bytes) without converting: a 1-element array makes the FMU read 3 bytes past it (garbage,
                // so false arrives as true). Padded with false, the first int is the value (little endian).
                ok = c.slave.writeBoolean(vr, new boolean[] {Boolean.parseBoolean(value), false, false, false}).isOK();
                break;
            default: throw new IllegalArgumentException("set " + c.name + "." + var + ": unknown type " + type);
        }
        check(ok, c, "fmi2Set" + type + "(" + var + ")");
    }

    public static void main(String[] args) throws IOException {
        if (args.length < 1) {
            System.err.println("usage: Fmi4jMaster CONFIG...");
            System.exit(2);
        }
        for (String config : args) run(config);
    }

    /** One run: the FMUs, parameters, wiring, algorithm and clock of the file {@code config}. */
    private static void run(String config) throws IOException {
        Map<String, Comp> comps = new LinkedHashMap<>();
        Map<String, Map<String, List<String[]>>> wiring = new LinkedHashMap<>(); // dst -> src -> [svar, dvar]
        List<String[]> sets = new ArrayList<>();
        List<String[]> records = new ArrayList<>();
        double t0 = 0.0, h = 0.0;
        long n = 0;
        String algorithm = "gauss-seidel", clock = "float", out = null;
        for (String line : Files.readAllLines(Path.of(config), StandardCharsets.UTF_8)) {
            String[] w = line.trim().split("\\s+");
            if (w.length == 0 || w[0].isEmpty() || w[0].startsWith("#")) continue;
            switch (w[0]) {
                case "fmu": comps.put(w[1], new Comp(w[1], w[2])); break;
                case "set": sets.add(w); break;
                case "connect":
                    wiring.computeIfAbsent(w[3], k -> new LinkedHashMap<>())
                          .computeIfAbsent(w[1], k -> new ArrayList<>()).add(new String[] {w[2], w[4]});
                    break;
                case "record": records.add(w); break;
                case "start": t0 = Double.parseDouble(w[1]); break;
                case "step": h = Double.parseDouble(w[1]); break;
                case "steps": n = Long.parseLong(w[1]); break;
                case "algorithm": algorithm = w[1]; break;
                case "clock": clock = w[1]; break;
                case "out": out = w[1]; break;
                default: throw new IllegalArgumentException(config + ": unknown directive " + w[0]);
            }
        }
        if (out == null || h <= 0 || n < 1) throw new IllegalArgumentException(config + ": out, step and steps are required");
        for (Map.Entry<String, Map<String, List<String[]>>> e : wiring.entrySet()) {
            Comp dst = comps.get(e.getKey());
            for (Map.Entry<String, List<String[]>> s : e.getValue().entrySet()) {
                Comp src = comps.get(s.getKey());
                long[] sv = new long[s.getValue().size()], dv = new long[sv.length];
                for (int i = 0; i < sv.length; i++) {
                    sv[i] = src.vr(s.getValue().get(i)[0]);
                    dv[i] = dst.vr(s.getValue().get(i)[1]);
                }
                dst.src.add(src);
                dst.srcVr.add(sv);
                dst.dstVr.add(dv);
            }
        }
        for (String[] s : sets) set(comps.get(s[1]), s[2], s[3], s[4]);
        List<Comp> order = new ArrayList<>(comps.values());
        for (Comp c : order) {
            check(c.slave.setupExperiment(t0, 0.0, 0.0), c, "fmi2SetupExperiment");
            check(c.slave.enterInitializationMode(), c, "fmi2EnterInitializationMode");
        }
        for (int pass = 0; pass < 2; pass++) for (Comp c : order) c.transfer();
        for (Comp c : order) check(c.slave.exitInitializationMode(), c, "fmi2ExitInitializationMode");

        // recorded variables: one read per component, in the order of the record lines
        Map<Comp, List<Integer>> recCols = new LinkedHashMap<>();
        for (int j = 0; j < records.size(); j++)
            recCols.computeIfAbsent(comps.get(records.get(j)[1]), k -> new ArrayList<>()).add(j);
        List<Comp> recComp = new ArrayList<>(recCols.keySet());
        long[][] recVr = new long[recComp.size()][];
        int[][] recIdx = new int[recComp.size()][];
        for (int i = 0; i < recComp.size(); i++) {
            List<Integer> cols = recCols.get(recComp.get(i));
            recVr[i] = new long[cols.size()];
            recIdx[i] = new int[cols.size()];
            for (int j = 0; j < cols.size(); j++) {
                recIdx[i][j] = cols.get(j);
                recVr[i][j] = recComp.get(i).vr(records.get(cols.get(j))[2]);
            }
        }
        double[] rowValues = new double[records.size()];
        long t0ns = Math.round(t0 * 1e9), hns = Math.round(h * 1e9);
        try (BufferedWriter wr = Files.newBufferedWriter(Path.of(out), StandardCharsets.UTF_8)) {
            StringBuilder head = new StringBuilder("time");
            for (String[] r : records) head.append(',').append(r[1]).append('.').append(r[2]);
            wr.write(head.append('\n').toString());
            double t = t0, acc = t0;
            for (long k = 0; ; k++) {
                StringBuilder row = new StringBuilder(Double.toHexString(t));
                for (int i = 0; i < recVr.length; i++) {
                    double[] v = new double[recVr[i].length];
                    check(recComp.get(i).slave.readReal(recVr[i], v).isOK(), recComp.get(i), "fmi2GetReal");
                    for (int j = 0; j < v.length; j++) rowValues[recIdx[i][j]] = v[j];
                }
                for (double x : rowValues) row.append(',').append(Double.toHexString(x));
                wr.write(row.append('\n').toString());
                if (k == n) break;
                double tk, hk;
                switch (clock) {
                    case "ns": tk = (t0ns + k * hns) / 1e9; hk = (t0ns + (k + 1) * hns) / 1e9 - tk; break;
                    case "accumulated": tk = acc; hk = h; acc += h; break;
                    case "float": tk = t0 + k * h; hk = h; break;
                    default: throw new IllegalArgumentException("clock " + clock);
                }
                if (algorithm.equals("jacobi")) {
                    for (Comp c : order) c.transfer();
                    for (Comp c : order) check(c.slave.doStep(tk, hk), c, "fmi2DoStep(t=" + tk + ")");
                } else {
                    for (Comp c : order) {
                        c.transfer();
                        check(c.slave.doStep(tk, hk), c, "fmi2DoStep(t=" + tk + ")");
                    }
                }
                switch (clock) {
                    case "ns": t = (t0ns + (k + 1) * hns) / 1e9; break;
                    case "accumulated": t = acc; break;
                    default: t = t0 + (k + 1) * h;
                }
            }
        }
        for (Comp c : order) {
            c.slave.terminate();
            c.slave.close();
            c.fmu.close();
        }
    }
}
