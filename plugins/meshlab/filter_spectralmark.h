// MeshLab filter plugin over spectralmark's C ABI (include/spectralmark.h): the filters
// "Watermark: embed" and "Watermark: detect". Written against MeshLab 2020.09's plugin
// interface (MeshFilterInterface, IID "vcg.meshlab.MeshFilterInterface/1.0"), the one
// Debian 12 ships; how to build and install it: README.md, "Use it from MeshLab".
#ifndef SPECTRALMARK_MESHLAB_FILTER_H
#define SPECTRALMARK_MESHLAB_FILTER_H

#include <common/interfaces.h>

class FilterSpectralMarkPlugin : public QObject, public MeshFilterInterface
{
	Q_OBJECT
	MESHLAB_PLUGIN_IID_EXPORTER(MESH_FILTER_INTERFACE_IID)
	Q_INTERFACES(MeshFilterInterface)

public:
	enum { FP_EMBED, FP_DETECT };

	FilterSpectralMarkPlugin();

	QString pluginName() const override;
	QString filterName(FilterIDType filter) const override;
	QString filterInfo(FilterIDType filter) const override;
	FilterClass getClass(QAction *a) override;
	FILTER_ARITY filterArity(QAction *) const override;
	int getPreConditions(QAction *) const override;
	int postCondition(QAction *) const override;
	void initParameterSet(QAction *, MeshModel &m, RichParameterList &par) override;
	bool applyFilter(QAction *action, MeshDocument &md, const RichParameterList &par,
	                 vcg::CallBackPos *cb) override;

private:
	bool embed(MeshModel &mm, const RichParameterList &par, vcg::CallBackPos *cb);
	bool detect(MeshModel &mm, const RichParameterList &par, vcg::CallBackPos *cb);
	// Sets the filter's error message (the GUI shows it) and logs it (meshlabserver prints
	// only the log), then returns false.
	bool fail(const QString &msg);
};

#endif
